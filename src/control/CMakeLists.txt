# Control layer: Riccati solver (riccati, dense_kernels), the ARS-LQR design (ars_lqr) and the
# AN-NDI baseline (an_ndi). SuiteSparse (KLU, UMFPACK) is found by the top level and linked here,
# privately: nothing in the layer calls it yet; the constrained controllers planned for this
# layer will. LAPACKE serves only the tests and benchmarks, which link it themselves.
icestab_library(icestab_control
  SOURCES riccati.cpp dense_kernels.cpp ars_lqr.cpp an_ndi.cpp margins.cpp
  PUBLIC icestab_model
  PRIVATE SuiteSparse::KLU SuiteSparse::UMFPACK)
# The Schur and Lyapunov kernels take square roots of non-negative sums only: without
# errno bookkeeping GCC emits a bare sqrtsd, with no test-and-branch before each — the bulge
# chase's reflectors are latency-bound. Results are unchanged (sqrtsd is what runs either way).
set_source_files_properties(dense_kernels.cpp PROPERTIES COMPILE_OPTIONS -fno-math-errno)
