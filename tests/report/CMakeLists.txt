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
