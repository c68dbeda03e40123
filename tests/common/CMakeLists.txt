icestab_add_test(NAME common_test SOURCES io_test.cpp csv_test.cpp LIBS icestab_common)
