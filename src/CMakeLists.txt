# One static library per layer; data flows model -> control -> sim -> campaign -> analysis -> cli
# (export: a results store as HDF5, beside report).
# A layer links only the layers below it, so an upward include fails to build.
function(icestab_library name)
  cmake_parse_arguments(ARG "" "" "SOURCES;PUBLIC;PRIVATE" ${ARGN})
  add_library(${name} STATIC ${ARG_SOURCES})
  target_include_directories(${name} PUBLIC
    "${PROJECT_SOURCE_DIR}/include" "${PROJECT_BINARY_DIR}/generated")
  target_link_libraries(${name} PUBLIC ${ARG_PUBLIC} PRIVATE icestab_warnings ${ARG_PRIVATE})
endfunction()

add_subdirectory(common)
add_subdirectory(model)
add_subdirectory(control)
add_subdirectory(sim)
add_subdirectory(campaign)
add_subdirectory(analysis)
add_subdirectory(report)
add_subdirectory(export)
add_subdirectory(cli)
