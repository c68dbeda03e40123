icestab_add_test(NAME sim_test
  SOURCES rk4_test.cpp open_loop_test.cpp closed_loop_test.cpp an_ndi_loop_test.cpp flight_test.cpp
    plant_test.cpp flight_margins_test.cpp ltv_test.cpp ltv_mpc_loop_test.cpp optimal_bound_test.cpp
  LIBS icestab_sim icestab_model icestab_test_support icestab_alloc_counter)
