# Google Benchmark programs (not tests: they are run by hand or by tools/icestab-dev bench, and
# their figures go to docs/performance.md).
function(icestab_add_benchmark)
  cmake_parse_arguments(ARG "" "NAME" "SOURCES;LIBS" ${ARGN})
  add_executable(${ARG_NAME} ${ARG_SOURCES})
  target_link_libraries(${ARG_NAME} PRIVATE ${ARG_LIBS} benchmark::benchmark icestab_warnings)
  target_compile_definitions(${ARG_NAME} PRIVATE ICESTAB_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
endfunction()

icestab_add_benchmark(NAME model_bench SOURCES model_bench.cpp LIBS icestab_sim icestab_model)
icestab_add_benchmark(NAME ars_lqr_bench SOURCES ars_lqr_bench.cpp
                      LIBS icestab_campaign icestab_sim icestab_control icestab_model)
icestab_add_benchmark(NAME an_ndi_bench SOURCES an_ndi_bench.cpp
                      LIBS icestab_sim icestab_control icestab_model)
# LTV-MPC: one step, one redesign, a 100 s climb (docs/performance.md, "LTV-MPC").
icestab_add_benchmark(NAME ltv_mpc_bench SOURCES ltv_mpc_bench.cpp
                      LIBS icestab_sim icestab_control icestab_model)
# The optimal-cost bound of a 100 s climb (docs/performance.md, "Optimal-cost bound").
icestab_add_benchmark(NAME optimal_bound_bench SOURCES optimal_bound_bench.cpp
                      LIBS icestab_campaign icestab_sim)
icestab_add_benchmark(NAME campaign_bench SOURCES campaign_bench.cpp LIBS icestab_campaign)
icestab_add_benchmark(NAME report_bench SOURCES report_bench.cpp LIBS icestab_report)
foreach(layer IN ITEMS control campaign analysis)
  if(EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/${layer}/CMakeLists.txt")
    add_subdirectory(${layer})
  endif()
endforeach()
