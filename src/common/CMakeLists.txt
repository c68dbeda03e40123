# Input validation, exact number text, files (one reader, one atomic writer), CSV and JSON: used
# by every layer's loaders and writers.
icestab_library(icestab_common
  SOURCES input_error.cpp toml_reader.cpp text.cpp io.cpp csv.cpp json.cpp
  PUBLIC tomlplusplus::tomlplusplus nlohmann_json::nlohmann_json)
