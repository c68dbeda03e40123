# Control-layer benchmarks: the CARE solver beside SLICOT sb02md and a LAPACKE ordered-Schur
# reference (docs/riccati.md records the figures).
find_package(SLICOT REQUIRED)
icestab_add_benchmark(NAME riccati_bench
  SOURCES riccati_bench.cpp
  LIBS icestab_control SLICOT::SLICOT LAPACKE::LAPACKE)
# The servo-augmented test system and the sb02md declaration are shared with the tests.
target_include_directories(riccati_bench PRIVATE "${PROJECT_SOURCE_DIR}/tests/control")

# Sparse QP core on aircraft-sized MPC QPs (docs/performance.md, "Sparse QP core").
icestab_add_benchmark(NAME qp_bench SOURCES qp_bench.cpp LIBS icestab_control)
# CHOLMOD's supernodal factorization of small dense SPD matrices: the kernel a condensed MPC
# QP would use (docs/performance.md, "LTV-MPC").
icestab_add_benchmark(NAME cholmod_bench SOURCES cholmod_bench.cpp LIBS SuiteSparse::CHOLMOD)

# Robustness margins of one frozen-time design (docs/performance.md records the figures).
icestab_add_benchmark(NAME margins_bench
  SOURCES margins_bench.cpp
  LIBS icestab_control icestab_model)
