icestab_add_test(NAME campaign_test
  SOURCES scenario_test.cpp
  LIBS icestab_campaign icestab_test_support)
