# Control-layer tests.
find_package(SLICOT REQUIRED)

# The Riccati sources again, compiled with EIGEN_RUNTIME_NO_MALLOC so that the no-allocation
# test can also forbid Eigen's allocator inside the library (the macro must be seen by the
# translation units that allocate). riccati_test links this copy instead of icestab_control.
add_library(icestab_control_nomalloc STATIC
  "${PROJECT_SOURCE_DIR}/src/control/riccati.cpp"
  "${PROJECT_SOURCE_DIR}/src/control/dense_kernels.cpp")
target_include_directories(icestab_control_nomalloc PUBLIC "${PROJECT_SOURCE_DIR}/include")
target_compile_definitions(icestab_control_nomalloc PUBLIC EIGEN_RUNTIME_NO_MALLOC)
target_link_libraries(icestab_control_nomalloc PUBLIC Eigen3::Eigen PRIVATE icestab_warnings)

icestab_add_test(NAME riccati_test
  SOURCES riccati_test.cpp
  LIBS icestab_control_nomalloc icestab_alloc_counter SLICOT::SLICOT LAPACKE::LAPACKE)

# ARS-LQR design (servo augmentation, Λ, gains, certificates), against independent computations.
icestab_add_test(NAME ars_lqr_test
  SOURCES ars_lqr_test.cpp
  LIBS icestab_control icestab_test_support icestab_alloc_counter)

# AN-NDI pieces (RBF network, k-means, observer and Lyapunov update) against hand values.
icestab_add_test(NAME an_ndi_test
  SOURCES an_ndi_test.cpp
  LIBS icestab_control icestab_test_support)

# Sparse QP core and the linear-MPC QP builder against cvxopt (tests/reference/qp_cvxopt.txt,
# tools/make_qp_reference.py). Linked with --wrap around the SuiteSparse calls so that the test
# counts the factorizations itself.
icestab_add_test(NAME qp_test
  SOURCES qp_test.cpp
  LIBS icestab_control icestab_alloc_counter)
target_link_options(qp_test PRIVATE
  "LINKER:--wrap=ldl_numeric,--wrap=ldl_symbolic,--wrap=amd_order")

# Robustness margins: analytic loops, the LQR guarantee, the loop assembly, and the scipy
# reference (tests/reference/margins_scipy.txt, tools/make_margins_reference.py).
icestab_add_test(NAME margins_test
  SOURCES margins_test.cpp
  LIBS icestab_control icestab_test_support icestab_alloc_counter)

# Van Loan discretization and the DARE against closed forms, a quadrature and scipy
# (tests/reference/dare_scipy.txt, tools/make_dare_reference.py).
icestab_add_test(NAME discrete_lqr_test
  SOURCES discrete_lqr_test.cpp
  LIBS icestab_control icestab_alloc_counter)

# LTV-MPC: the unconstrained first move against the discrete LQR of ARS-LQR's servo model,
# limits over the plan, the fallback, no allocation, the SuiteSparse calls.
icestab_add_test(NAME ltv_mpc_test
  SOURCES ltv_mpc_test.cpp
  LIBS icestab_control icestab_test_support icestab_alloc_counter)
# Counts the SuiteSparse factorizations the LTV-MPC's QPs make (linked with --wrap).
target_link_options(ltv_mpc_test PRIVATE "LINKER:--wrap=ldl_numeric,--wrap=amd_order")
