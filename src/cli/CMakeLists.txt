# The icestab command: parse, call the library, print. CLI11 is included in this one unit.
add_executable(icestab main.cpp)
target_link_libraries(icestab PRIVATE icestab_campaign icestab_report icestab_export
                      icestab_warnings
                      CLI11::CLI11)
target_include_directories(icestab PRIVATE "${PROJECT_BINARY_DIR}/generated")
if(ICESTAB_MPI)
  target_compile_definitions(icestab PRIVATE ICESTAB_HAVE_MPI=1)
endif()
