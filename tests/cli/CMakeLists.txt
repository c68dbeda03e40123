icestab_add_test(NAME cli_test SOURCES cli_test.cpp LIBS icestab_common)
target_compile_definitions(cli_test PRIVATE ICESTAB_EXE="$<TARGET_FILE:icestab>")
add_dependencies(cli_test icestab)

# Every frozen-time design of fig12_cruise recomputed by scipy from the --dump-frozen file.
add_test(NAME Cli.FrozenDumpAgreesWithScipy
  COMMAND sh -c "$<TARGET_FILE:icestab> simulate campaigns/paper/fig12_cruise.toml --out \"$TMPDIR_ICESTAB\" --dump-frozen \"$TMPDIR_ICESTAB/frozen.jsonl\" > /dev/null && /usr/bin/python3 tools/check_frozen_dump.py \"$TMPDIR_ICESTAB/frozen.jsonl\""
  WORKING_DIRECTORY "${PROJECT_SOURCE_DIR}")
set_tests_properties(Cli.FrozenDumpAgreesWithScipy PROPERTIES
  ENVIRONMENT "TMPDIR_ICESTAB=${PROJECT_BINARY_DIR}/test_out/frozen_dump"
  PASS_REGULAR_EXPRESSION "designs checked, 0 disagree")
