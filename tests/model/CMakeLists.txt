icestab_add_test(NAME model_test
  SOURCES aircraft_test.cpp atmosphere_test.cpp dynamics_test.cpp icing_test.cpp trim_test.cpp
          test_aircraft.cpp
  LIBS icestab_model icestab_common)
target_include_directories(model_test PRIVATE "${PROJECT_SOURCE_DIR}/tests")
