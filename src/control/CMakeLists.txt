# Control layer: Riccati solver (riccati, dense_kernels) and the ARS-LQR design (ars_lqr).
# SuiteSparse (KLU, UMFPACK) and LAPACKE are found by the top level and linked here, privately:
# the linear-algebra kernels of the controllers live in this layer.
icestab_library(icestab_control
  SOURCES riccati.cpp dense_kernels.cpp ars_lqr.cpp an_ndi.cpp
  PUBLIC icestab_model
  PRIVATE LAPACKE::LAPACKE SuiteSparse::KLU SuiteSparse::UMFPACK)
# The Schur and Lyapunov kernels take square roots of non-negative sums only: without
# errno bookkeeping GCC emits a bare sqrtsd, with no test-and-branch before each — the bulge
# chase's reflectors are latency-bound. Results are unchanged (sqrtsd is what runs either way).
set_source_files_properties(dense_kernels.cpp PROPERTIES COMPILE_OPTIONS -fno-math-errno)
