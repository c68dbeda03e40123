icestab_add_test(NAME model_test
  SOURCES aircraft_test.cpp atmosphere_test.cpp dynamics_test.cpp icing_test.cpp trim_test.cpp
          turbulence_test.cpp
  LIBS icestab_model icestab_common icestab_test_support icestab_alloc_counter)
