icestab_add_test(NAME analysis_test SOURCES hull_test.cpp LIBS icestab_analysis)
