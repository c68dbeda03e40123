icestab_library(icestab_model
  SOURCES aircraft.cpp icing.cpp dynamics.cpp trim.cpp turbulence.cpp plant.cpp
  PUBLIC Eigen3::Eigen
  PRIVATE icestab_common)
