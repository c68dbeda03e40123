# FindLAPACKE.cmake — Debian's liblapacke-dev has no CMake config. Defines LAPACKE::LAPACKE
# (lapacke + the reference or OpenBLAS LAPACK behind it).
include(FindPackageHandleStandardArgs)
find_path(LAPACKE_INCLUDE_DIR NAMES lapacke.h)
find_library(LAPACKE_LIBRARY NAMES lapacke)
find_package(LAPACK QUIET)
find_package_handle_standard_args(LAPACKE REQUIRED_VARS LAPACKE_LIBRARY LAPACKE_INCLUDE_DIR LAPACK_FOUND)
if(LAPACKE_FOUND AND NOT TARGET LAPACKE::LAPACKE)
  add_library(LAPACKE::LAPACKE UNKNOWN IMPORTED)
  set_target_properties(LAPACKE::LAPACKE PROPERTIES
    IMPORTED_LOCATION "${LAPACKE_LIBRARY}"
    INTERFACE_INCLUDE_DIRECTORIES "${LAPACKE_INCLUDE_DIR}"
    INTERFACE_LINK_LIBRARIES "${LAPACK_LIBRARIES}")
endif()
mark_as_advanced(LAPACKE_INCLUDE_DIR LAPACKE_LIBRARY)
