# Report figures and the self-contained HTML page, checked in headless Chromium
# (tools/report_figures.py, tools/check_report_html.py; Debian packages python3-matplotlib and
# chromium, installed by tools/icestab-dev). Exit code 77 (no chromium) is a skip.
add_test(NAME Report.HtmlOpensInHeadlessChromium
         COMMAND bash "${CMAKE_CURRENT_SOURCE_DIR}/report_figures_test.sh" "$<TARGET_FILE:icestab>"
         WORKING_DIRECTORY "${PROJECT_SOURCE_DIR}")
set_tests_properties(Report.HtmlOpensInHeadlessChromium PROPERTIES
                     TIMEOUT 300
                     SKIP_RETURN_CODE 77
                     LABELS "report;browser")

# The report's true-loop sections (docs/report.md, "True loop") against an independent
# computation from runs.csv in numpy (tests/report/check_true_loop_report.py), on the small
# design-model campaigns of tests/report/data/; a second report of the store byte-identical; a
# store whose plant is its design model without the new sections.
add_test(NAME Report.TrueLoopSectionsAgreeWithRunsCsv
         COMMAND bash "${CMAKE_CURRENT_SOURCE_DIR}/true_loop_report_test.sh" "$<TARGET_FILE:icestab>"
         WORKING_DIRECTORY "${PROJECT_SOURCE_DIR}")
set_tests_properties(Report.TrueLoopSectionsAgreeWithRunsCsv PROPERTIES TIMEOUT 300 LABELS "report")

# The report's robustness margins (docs/report.md, "Robustness margins": margins.csv, the
# margin envelopes, the re-flown worst designs' frequency responses, the step table's and the
# controller comparison's margins) against independent computations from frozen.bin and
# runs.csv in numpy (tests/report/check_margins_report.py, check_margin_envelopes_report.py),
# on tests/report/data/margins_small.toml and margins_comparison.toml; a store without margins
# (campaigns/smoke.toml) without any of it.
add_test(NAME Report.MarginsSectionAgreesWithFrozenBin
         COMMAND bash "${CMAKE_CURRENT_SOURCE_DIR}/margins_report_test.sh" "$<TARGET_FILE:icestab>"
         WORKING_DIRECTORY "${PROJECT_SOURCE_DIR}")
set_tests_properties(Report.MarginsSectionAgreesWithFrozenBin PROPERTIES TIMEOUT 300 LABELS "report")

# The report's frozen time against time-varying (docs/report.md, "Frozen time against
# time-varying": ltv_groups.csv, ltv_disagreements.csv, the step table's time-varying columns,
# report.require_ltv_certificate) against an independent computation from runs.csv and
# campaign.toml in numpy (tests/report/check_ltv_report.py), on tests/report/data/ltv_small.toml;
# a store without the analysis (campaigns/smoke.toml) without any of it.
add_test(NAME Report.LtvSectionsAgreeWithRunsCsv
         COMMAND bash "${CMAKE_CURRENT_SOURCE_DIR}/ltv_report_test.sh" "$<TARGET_FILE:icestab>"
         WORKING_DIRECTORY "${PROJECT_SOURCE_DIR}")
set_tests_properties(Report.LtvSectionsAgreeWithRunsCsv PROPERTIES TIMEOUT 300 LABELS "report")
