icestab_library(icestab_sim
  SOURCES open_loop.cpp
  PUBLIC icestab_model)
