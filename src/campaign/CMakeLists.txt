icestab_library(icestab_campaign
  SOURCES campaign.cpp scenario.cpp scenario_outputs.cpp run_execution.cpp frozen_format.cpp
    run_row.cpp journal.cpp manifest.cpp results_store.cpp results_reader.cpp engine.cpp
    dispersions.cpp plant_reader.cpp
  PUBLIC icestab_sim icestab_model icestab_common
  PRIVATE OpenMP::OpenMP_CXX)
