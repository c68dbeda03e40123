icestab_add_test(NAME campaign_test
  SOURCES scenario_test.cpp paper_scenarios_test.cpp engine_test.cpp campaign_file_test.cpp
    plant_campaign_test.cpp ltv_mpc_campaign_test.cpp journal_test.cpp
    optimal_bound_campaign_test.cpp
  LIBS icestab_campaign icestab_test_support)
target_compile_definitions(campaign_test PRIVATE ICESTAB_EXE="$<TARGET_FILE:icestab>")
add_dependencies(campaign_test icestab)
