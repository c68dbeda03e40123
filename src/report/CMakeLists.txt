# Report layer: tables and report.md from a results directory (figures drawn by a tools/ script
# in a later step).
icestab_library(icestab_report
  SOURCES report.cpp
  PUBLIC icestab_analysis)
target_compile_definitions(icestab_report PRIVATE ICESTAB_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
