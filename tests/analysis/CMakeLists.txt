icestab_add_test(NAME analysis_test SOURCES hull_test.cpp analysis_test.cpp
  LIBS icestab_report icestab_analysis icestab_campaign)
