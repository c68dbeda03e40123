icestab_library(icestab_campaign
  SOURCES scenario.cpp scenario_run.cpp
  PUBLIC icestab_sim icestab_model icestab_common)
