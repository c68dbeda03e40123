# FindSLICOT.cmake — Debian's libslicot-dev ships a library and no header or CMake files.
# Defines SLICOT::SLICOT; callers declare the Fortran routines they use themselves.
# Used only by tests and benchmarks, as an independent reference.
include(FindPackageHandleStandardArgs)
find_library(SLICOT_LIBRARY NAMES slicot)
find_package(LAPACK QUIET)
find_package_handle_standard_args(SLICOT REQUIRED_VARS SLICOT_LIBRARY LAPACK_FOUND)
if(SLICOT_FOUND AND NOT TARGET SLICOT::SLICOT)
  add_library(SLICOT::SLICOT UNKNOWN IMPORTED)
  set_target_properties(SLICOT::SLICOT PROPERTIES
    IMPORTED_LOCATION "${SLICOT_LIBRARY}"
    INTERFACE_LINK_LIBRARIES "${LAPACK_LIBRARIES}")
endif()
mark_as_advanced(SLICOT_LIBRARY)
