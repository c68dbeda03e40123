icestab_library(icestab_sim
  SOURCES open_loop.cpp closed_loop.cpp an_ndi_loop.cpp ltv_mpc_loop.cpp flight.cpp ltv.cpp optimal_bound.cpp
  PUBLIC icestab_control icestab_model PRIVATE icestab_common)
