// SPDX-License-Identifier: GPL-3.0-or-later
// What the fastest SuiteSparse route for the LTV-MPC's QP could cost per interior-point
// iteration (docs/performance.md, "The last SuiteSparse route"): CHOLMOD's supernodal
// Cholesky (cholmod_factorize, BLAS inside) of a dense n×n SPD matrix — the condensed Hessian
// of an MPC QP in its inputs alone is dense with n = Np·nu (60 at Np = 30) — and its solve.
// Not the project's QP (which does not condense); a measurement of the kernel.
#include <benchmark/benchmark.h>

#include <suitesparse/cholmod.h>

#include <random>
#include <vector>

namespace {

void BM_CholmodSupernodalDense(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0));
  cholmod_common c;
  cholmod_start(&c);
  c.supernodal = CHOLMOD_SUPERNODAL;
  c.nmethods = 1;
  c.method[0].ordering = CHOLMOD_NATURAL;  // dense: no ordering helps
  // The upper triangle of M = RR' + nI, R standard normal: SPD, condition ~ 10.
  cholmod_sparse* a = cholmod_allocate_sparse(n, n, static_cast<std::size_t>(n) * (n + 1) / 2, 1, 1,
                                              1, CHOLMOD_REAL, &c);
  auto* p = static_cast<int*>(a->p);
  auto* i = static_cast<int*>(a->i);
  auto* x = static_cast<double*>(a->x);
  std::mt19937 gen(1);
  std::normal_distribution<double> normal;
  std::vector<double> r(static_cast<std::size_t>(n) * n);
  for (double& v : r) v = normal(gen);
  int nz = 0;
  for (int col = 0; col < n; ++col) {
    p[col] = nz;
    for (int row = 0; row <= col; ++row) {
      double s = row == col ? n : 0.0;
      for (int k = 0; k < n; ++k) s += r[row * n + k] * r[col * n + k];
      i[nz] = row;
      x[nz] = s;
      ++nz;
    }
  }
  p[n] = nz;
  cholmod_factor* l = cholmod_analyze(a, &c);
  cholmod_factorize(a, l, &c);  // numeric, for the solves
  cholmod_dense* b = cholmod_ones(n, 1, CHOLMOD_REAL, &c);
  const bool solve = state.range(1) != 0;
  for (auto _ : state) {
    if (solve) {
      cholmod_dense* y = cholmod_solve(CHOLMOD_A, l, b, &c);
      benchmark::DoNotOptimize(y->x);
      cholmod_free_dense(&y, &c);
    } else {
      cholmod_factorize(a, l, &c);
      benchmark::DoNotOptimize(l->x);
    }
    if (c.status != CHOLMOD_OK) state.SkipWithError("CHOLMOD failed");
  }
  state.counters["supernodal"] = l->is_super;
  cholmod_free_dense(&b, &c);
  cholmod_free_factor(&l, &c);
  cholmod_free_sparse(&a, &c);
  cholmod_finish(&c);
}
// n = 10…120; the second argument: 0 factorize (after one analysis), 1 solve.
BENCHMARK(BM_CholmodSupernodalDense)
    ->ArgsProduct({{10, 20, 30, 40, 50, 60, 120}, {0, 1}})
    ->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
