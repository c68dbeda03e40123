icestab_add_test(NAME cli_test SOURCES cli_test.cpp LIBS icestab_common)
target_compile_definitions(cli_test PRIVATE ICESTAB_EXE="$<TARGET_FILE:icestab>")
add_dependencies(cli_test icestab)
