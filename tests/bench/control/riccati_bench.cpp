// SPDX-License-Identifier: GPL-3.0-or-later
// CARE solve times for the servo-augmented aircraft-like system (n = 7, m = 2, the paper's
// weights Q = diag(1e-11, 5e-13, 0.2, 40, 0.2, 0.2, 1e-6), R = diag(40, 4000)): our cold and
// warm paths, SLICOT sb02md, and a plain LAPACKE ordered Schur (dgees + select, _work
// variants). All inputs and workspaces are built outside the timed loops. Run with
// OPENBLAS_NUM_THREADS=1 (LAPACK is OpenBLAS's on Debian).
#include <benchmark/benchmark.h>
#include <lapacke.h>

#include <chrono>
#include <vector>

#include "care_test_support.hpp"
#include "icestab/control/riccati.hpp"

namespace icestab {
namespace {

using Mat7 = Eigen::Matrix<double, 7, 7>;
using Mat72 = Eigen::Matrix<double, 7, 2>;
using Mat2 = Eigen::Matrix<double, 2, 2>;
using Mat27 = Eigen::Matrix<double, 2, 7>;

struct ServoInputs {
  Mat7 A, A_next, Q;
  Mat72 B;
  Mat2 R;
  Mat27 K_previous;  // cold gain at the previous frozen time
};

ServoInputs MakeInputs() {
  const care_test::CareProblem p = care_test::ServoProblem(5);
  ServoInputs in;
  in.A = p.A;
  in.Q = p.Q;
  in.B = p.B;
  in.R = p.R;
  in.A_next = p.A;
  in.A_next.bottomRightCorner(5, 5) *= 1.01;  // the next frozen time: 1 % drift
  CareSolver solver;
  in.K_previous = solver.Solve(in.A, in.B, in.Q, in.R).K;
  return in;
}

// Benchmark argument → solver options, to attribute the fast path's devices: 0 the defaults;
// 1 chord steps and shift hints off; 2 shift hints on, chord steps only from the Hamiltonian
// basis (chord_residual 1e-12 is never reached by Kleinman's step here); 3 chord steps on,
// shift hints off; 4 the reference path (CareMethod::kReference).
CareOptions Options(std::int64_t variant) {
  CareOptions o;
  if (variant == 4) o.method = CareMethod::kReference;
  if (variant == 1) {
    o.chord_residual = 0.0;
    o.shift_hints = false;
  }
  if (variant == 2) o.chord_residual = 1e-12;
  if (variant == 3) o.shift_hints = false;
  return o;
}

void BM_CareCold(benchmark::State& state) {
  const ServoInputs in = MakeInputs();
  CareSolver solver(Options(state.range(0)));
  for (auto _ : state) {
    const CareResult& r = solver.Solve(in.A_next, in.B, in.Q, in.R);
    benchmark::DoNotOptimize(r.P.data());
  }
  const CareResult& r = solver.Solve(in.A_next, in.B, in.Q, in.R);
  if (!r.ok()) state.SkipWithError(r.message.c_str());
  state.counters["newton_steps"] = r.newton_iterations;
  state.counters["chord_steps"] = r.chord_iterations;
  state.counters["residual"] = r.relative_residual;
}
BENCHMARK(BM_CareCold)->Arg(0)->Arg(1)->Arg(4);

void BM_CareWarm(benchmark::State& state) {
  // The sequence of a run: the solver last solved the previous frozen time (A, whose
  // solution is K_previous), whose balancing and closed-loop eigenvalues (the shift hints of
  // Kleinman's QR) it keeps; the timed solve is the next frozen time from K_previous. The
  // untimed solve at A restores that state before every timed one (manual timing, so that
  // the timed solve never sees hints of its own solution).
  const ServoInputs in = MakeInputs();
  CareSolver solver(Options(state.range(0)));
  for (auto _ : state) {
    benchmark::DoNotOptimize(solver.SolveWarm(in.A, in.B, in.Q, in.R, in.K_previous).P.data());
    const auto start = std::chrono::steady_clock::now();
    const CareResult& r = solver.SolveWarm(in.A_next, in.B, in.Q, in.R, in.K_previous);
    benchmark::DoNotOptimize(r.P.data());
    const auto stop = std::chrono::steady_clock::now();
    state.SetIterationTime(std::chrono::duration<double>(stop - start).count());
  }
  solver.SolveWarm(in.A, in.B, in.Q, in.R, in.K_previous);
  const CareResult& r = solver.SolveWarm(in.A_next, in.B, in.Q, in.R, in.K_previous);
  if (!r.ok() || r.path != CarePath::kWarm) state.SkipWithError("warm path not taken");
  state.counters["newton_steps"] = r.newton_iterations;
  state.counters["chord_steps"] = r.chord_iterations;
  state.counters["residual"] = r.relative_residual;
}
BENCHMARK(BM_CareWarm)->Arg(0)->Arg(1)->Arg(2)->Arg(3)->Arg(4)->UseManualTime();

void BM_SlicotSb02md(benchmark::State& state) {
  const ServoInputs in = MakeInputs();
  const int n = 7, n2 = 14;
  const Eigen::Matrix<double, 7, 7> G = in.B * in.R.llt().solve(in.B.transpose());
  Eigen::Matrix<double, 7, 7> a, g, q;
  std::vector<double> wr(n2), wi(n2), s(n2 * n2), u(n2 * n2);
  const int ldwork = 6 * n + 64 * n2;
  std::vector<double> dwork(ldwork);
  std::vector<int> iwork(n2), bwork(n2);
  double rcond = 0;
  int info = 0;
  for (auto _ : state) {
    a = in.A_next;
    g = G;
    q = in.Q;
    sb02md_("C", "D", "U", "G", "S", &n, a.data(), &n, g.data(), &n, q.data(), &n, &rcond,
            wr.data(), wi.data(), s.data(), &n2, u.data(), &n2, iwork.data(), dwork.data(),
            &ldwork, bwork.data(), &info, 1, 1, 1, 1, 1);
    benchmark::DoNotOptimize(q.data());
  }
  if (info != 0) state.SkipWithError("sb02md failed");
}
BENCHMARK(BM_SlicotSb02md);

lapack_logical SelectStable(const double* wr, const double* /*wi*/) { return *wr < 0.0; }

void BM_LapackeOrderedSchur(benchmark::State& state) {
  // H = [[A, −G], [−Q, −A']], dgees with select (stable first), P = U21·U11⁻¹ by dgetrf/dgetrs
  // on U11' P' = U21'. No scaling, no refinement: the bare Laub method.
  const ServoInputs in = MakeInputs();
  const int n = 7, n2 = 14;
  const Eigen::Matrix<double, 7, 7> G = in.B * in.R.llt().solve(in.B.transpose());
  Eigen::Matrix<double, 14, 14> H0, H, U;
  H0 << in.A_next, -G, -in.Q, -in.A_next.transpose();
  std::vector<double> wr(n2), wi(n2);
  std::vector<lapack_logical> bwork(n2);
  lapack_int sdim = 0;
  double query = 0;
  H = H0;
  LAPACKE_dgees_work(LAPACK_COL_MAJOR, 'V', 'S', SelectStable, n2, H.data(), n2, &sdim, wr.data(),
                     wi.data(), U.data(), n2, &query, -1, bwork.data());
  std::vector<double> work(static_cast<std::size_t>(query));
  Eigen::Matrix<double, 7, 7> U11t, P;
  std::vector<lapack_int> ipiv(n);
  lapack_int info = 0;
  for (auto _ : state) {
    H = H0;
    info = LAPACKE_dgees_work(LAPACK_COL_MAJOR, 'V', 'S', SelectStable, n2, H.data(), n2, &sdim,
                              wr.data(), wi.data(), U.data(), n2, work.data(),
                              static_cast<lapack_int>(work.size()), bwork.data());
    U11t = U.topLeftCorner<7, 7>().transpose();
    P = U.bottomLeftCorner<7, 7>().transpose();
    info |= LAPACKE_dgetrf_work(LAPACK_COL_MAJOR, n, n, U11t.data(), n, ipiv.data());
    info |= LAPACKE_dgetrs_work(LAPACK_COL_MAJOR, 'N', n, n, U11t.data(), n, ipiv.data(),
                                P.data(), n);
    benchmark::DoNotOptimize(P.data());
  }
  if (info != 0 || sdim != n) state.SkipWithError("dgees/dgetrs failed");
}
BENCHMARK(BM_LapackeOrderedSchur);

// Kernels of the solver on the same system: a 7×7 closed-loop Schur form with and without
// vectors, the 14×14 Hamiltonian's, the reordering of the latter, and a 7×7 quasi-triangular
// Lyapunov solve.
struct KernelInputs {
  LyapunovMatrix Ac;     // A − BK of the cold solution (n = 7)
  SchurMatrix H;         // the unbalanced Hamiltonian (2n = 14)
  LyapunovMatrix Tc;     // Schur form of Ac
  LyapunovMatrix C;      // symmetric right-hand side
};

KernelInputs MakeKernelInputs() {
  const ServoInputs in = MakeInputs();
  CareSolver solver;
  const CareResult& r = solver.Solve(in.A_next, in.B, in.Q, in.R);
  KernelInputs k;
  k.Ac = in.A_next - in.B * r.K;
  const Mat7 G = in.B * in.R.llt().solve(in.B.transpose());
  k.H.resize(14, 14);
  k.H << in.A_next, -G, -in.Q, -in.A_next.transpose();
  k.Tc = k.Ac;
  LyapunovMatrix Z;
  RealSchurInPlace(k.Tc, Z, false);
  k.C = -(in.Q + r.K.transpose() * in.R * r.K);
  return k;
}

void BM_KernelSchur7(benchmark::State& state) {
  const KernelInputs k = MakeKernelInputs();
  const bool vectors = state.range(0) != 0;
  LyapunovMatrix T, Z;
  for (auto _ : state) {
    T = k.Ac;
    benchmark::DoNotOptimize(RealSchurInPlace(T, Z, vectors));
  }
}
BENCHMARK(BM_KernelSchur7)->Arg(0)->Arg(1);

void BM_KernelSchur14(benchmark::State& state) {
  const KernelInputs k = MakeKernelInputs();
  SchurMatrix T, Z;
  for (auto _ : state) {
    T = k.H;
    benchmark::DoNotOptimize(RealSchurInPlace(T, Z, true));
  }
}
BENCHMARK(BM_KernelSchur14);

void BM_KernelReorder14(benchmark::State& state) {
  const KernelInputs k = MakeKernelInputs();
  SchurMatrix T0 = k.H, Z0, T, Z;
  RealSchurInPlace(T0, Z0, true);
  for (auto _ : state) {
    T = T0;
    Z = Z0;
    benchmark::DoNotOptimize(ReorderSchurStableFirst(T, Z));
  }
}
BENCHMARK(BM_KernelReorder14);

void BM_KernelLyapunov7(benchmark::State& state) {
  const KernelInputs k = MakeKernelInputs();
  LyapunovMatrix C;
  for (auto _ : state) {
    C = k.C;
    SolveQuasiTriangularLyapunov(k.Tc, C);
    benchmark::DoNotOptimize(C.data());
  }
}
BENCHMARK(BM_KernelLyapunov7);

void BM_CareColdLargest(benchmark::State& state) {
  // n = 16, m = 4 (the bound): a random system, for scale.
  std::mt19937_64 rng(3);
  std::normal_distribution<double> normal(0.0, 1.0);
  Eigen::Matrix<double, 16, 16> A, Q;
  Eigen::Matrix<double, 16, 4> B;
  Eigen::Matrix<double, 4, 4> R;
  for (int i = 0; i < A.size(); ++i) A.data()[i] = normal(rng);
  for (int i = 0; i < B.size(); ++i) B.data()[i] = normal(rng);
  Q.setIdentity();
  R.setIdentity();
  CareSolver solver;
  for (auto _ : state) {
    const CareResult& r = solver.Solve(A, B, Q, R);
    benchmark::DoNotOptimize(r.P.data());
  }
  if (!solver.Solve(A, B, Q, R).ok()) state.SkipWithError("not solved");
}
BENCHMARK(BM_CareColdLargest);

}  // namespace
}  // namespace icestab

BENCHMARK_MAIN();
