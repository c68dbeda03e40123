# Report layer: the report's tables (one table model rendered to CSV, Markdown and HTML),
# report.md and index.html from a results directory; figures drawn by tools/report_figures.py.
icestab_library(icestab_report
  SOURCES table.cpp report_tables.cpp true_loop.cpp margins_summary.cpp ltv_summary.cpp worst_design.cpp figures.cpp
    report.cpp
  PUBLIC icestab_analysis)
target_compile_definitions(icestab_report PRIVATE ICESTAB_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
