# Control layer: Riccati solver (riccati, dense_kernels), the ARS-LQR design (ars_lqr), the
# AN-NDI baseline (an_ndi), the discrete LQR of the MPC (discrete_lqr) and the sparse QP core (qp, qp_kkt, qp_mpc), whose KKT systems
# SuiteSparse AMD orders and SuiteSparse LDL factors (linked privately). LAPACKE serves only
# the tests and benchmarks, which link it themselves.
find_package(SuiteSparse REQUIRED COMPONENTS LDL AMD)
icestab_library(icestab_control
  SOURCES riccati.cpp dense_kernels.cpp ars_lqr.cpp an_ndi.cpp margins.cpp
          qp.cpp qp_kkt.cpp qp_normal.cpp qp_condensed.cpp qp_mpc.cpp discrete_lqr.cpp ltv_mpc.cpp
  PUBLIC icestab_model
  PRIVATE SuiteSparse::LDL SuiteSparse::AMD SuiteSparse::KLU SuiteSparse::UMFPACK)
# The Schur and Lyapunov kernels take square roots of non-negative sums only: without
# errno bookkeeping GCC emits a bare sqrtsd, with no test-and-branch before each — the bulge
# chase's reflectors are latency-bound. Results are unchanged (sqrtsd is what runs either way).
set_source_files_properties(dense_kernels.cpp PROPERTIES COMPILE_OPTIONS -fno-math-errno)
