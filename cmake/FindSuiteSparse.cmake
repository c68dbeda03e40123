# FindSuiteSparse.cmake — Debian 12's SuiteSparse 5.12 ships neither CMake config
# files nor pkg-config files, so this module finds the headers (in the
# `suitesparse/` folder of the system include directory) and the libraries, and
# defines imported targets:
#
#   SuiteSparse::Config  SuiteSparse::AMD  SuiteSparse::COLAMD  SuiteSparse::BTF
#   SuiteSparse::KLU     SuiteSparse::UMFPACK  SuiteSparse::CHOLMOD  SuiteSparse::LDL
#
# Components may be requested: find_package(SuiteSparse REQUIRED COMPONENTS KLU UMFPACK).
# Without components, KLU and UMFPACK are required.
include(FindPackageHandleStandardArgs)

find_path(SuiteSparse_INCLUDE_DIR NAMES SuiteSparse_config.h
          PATH_SUFFIXES suitesparse)

# component -> header, library, dependencies (other components)
set(_ss_Config_header SuiteSparse_config.h)
set(_ss_Config_lib suitesparseconfig)
set(_ss_Config_deps "")
set(_ss_AMD_header amd.h)
set(_ss_AMD_lib amd)
set(_ss_AMD_deps Config)
set(_ss_COLAMD_header colamd.h)
set(_ss_COLAMD_lib colamd)
set(_ss_COLAMD_deps Config)
set(_ss_BTF_header btf.h)
set(_ss_BTF_lib btf)
set(_ss_BTF_deps Config)
set(_ss_KLU_header klu.h)
set(_ss_KLU_lib klu)
set(_ss_KLU_deps AMD COLAMD BTF Config)
set(_ss_CHOLMOD_header cholmod.h)
set(_ss_CHOLMOD_lib cholmod)
set(_ss_CHOLMOD_deps AMD COLAMD Config)
set(_ss_LDL_header ldl.h)
set(_ss_LDL_lib ldl)
set(_ss_LDL_deps Config)
set(_ss_UMFPACK_header umfpack.h)
set(_ss_UMFPACK_lib umfpack)
set(_ss_UMFPACK_deps AMD CHOLMOD Config)

if(NOT SuiteSparse_FIND_COMPONENTS)
  set(SuiteSparse_FIND_COMPONENTS KLU UMFPACK)
  foreach(_c IN LISTS SuiteSparse_FIND_COMPONENTS)
    set(SuiteSparse_FIND_REQUIRED_${_c} TRUE)
  endforeach()
endif()

# Close the requested set over the dependencies.
set(_ss_wanted ${SuiteSparse_FIND_COMPONENTS})
set(_ss_all "")
while(_ss_wanted)
  list(POP_FRONT _ss_wanted _c)
  if(NOT _c IN_LIST _ss_all)
    list(APPEND _ss_all ${_c})
    list(APPEND _ss_wanted ${_ss_${_c}_deps})
  endif()
endwhile()

foreach(_c IN LISTS _ss_all)
  if(NOT DEFINED _ss_${_c}_lib)
    message(FATAL_ERROR "FindSuiteSparse: unknown component '${_c}'")
  endif()
  find_library(SuiteSparse_${_c}_LIBRARY NAMES ${_ss_${_c}_lib})
  if(SuiteSparse_${_c}_LIBRARY AND SuiteSparse_INCLUDE_DIR
     AND EXISTS "${SuiteSparse_INCLUDE_DIR}/${_ss_${_c}_header}")
    set(SuiteSparse_${_c}_FOUND TRUE)
  else()
    set(SuiteSparse_${_c}_FOUND FALSE)
  endif()
endforeach()

if(SuiteSparse_INCLUDE_DIR AND EXISTS "${SuiteSparse_INCLUDE_DIR}/SuiteSparse_config.h")
  file(STRINGS "${SuiteSparse_INCLUDE_DIR}/SuiteSparse_config.h" _ss_ver
       REGEX "^#define SUITESPARSE_(MAIN|SUB)_VERSION[ \t]+[0-9]+")
  string(REGEX REPLACE ".*MAIN_VERSION[ \t]+([0-9]+).*" "\\1" _ss_major "${_ss_ver}")
  string(REGEX REPLACE ".*SUB_VERSION[ \t]+([0-9]+).*" "\\1" _ss_minor "${_ss_ver}")
  set(SuiteSparse_VERSION "${_ss_major}.${_ss_minor}")
endif()

find_package_handle_standard_args(SuiteSparse
  REQUIRED_VARS SuiteSparse_INCLUDE_DIR
  VERSION_VAR SuiteSparse_VERSION
  HANDLE_COMPONENTS)

if(SuiteSparse_FOUND)
  foreach(_c IN LISTS _ss_all)
    if(SuiteSparse_${_c}_FOUND AND NOT TARGET SuiteSparse::${_c})
      add_library(SuiteSparse::${_c} UNKNOWN IMPORTED)
      set_target_properties(SuiteSparse::${_c} PROPERTIES
        IMPORTED_LOCATION "${SuiteSparse_${_c}_LIBRARY}"
        INTERFACE_INCLUDE_DIRECTORIES "${SuiteSparse_INCLUDE_DIR}")
    endif()
  endforeach()
  foreach(_c IN LISTS _ss_all)
    if(TARGET SuiteSparse::${_c})
      set(_links "")
      foreach(_d IN LISTS _ss_${_c}_deps)
        if(TARGET SuiteSparse::${_d})
          list(APPEND _links SuiteSparse::${_d})
        endif()
      endforeach()
      if(_links)
        set_property(TARGET SuiteSparse::${_c} PROPERTY INTERFACE_LINK_LIBRARIES "${_links}")
      endif()
    endif()
  endforeach()
endif()
mark_as_advanced(SuiteSparse_INCLUDE_DIR)
