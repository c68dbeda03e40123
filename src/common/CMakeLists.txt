# Input validation, exact number text, atomic files: used by every layer's loaders and writers.
icestab_library(icestab_common
  SOURCES input_error.cpp toml_reader.cpp text.cpp
  PUBLIC tomlplusplus::tomlplusplus)
