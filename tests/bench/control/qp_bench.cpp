// SPDX-License-Identifier: GPL-3.0-or-later
// Sparse QP core on MPC QPs of the aircraft's size (nx = 7 states, nu = 2 inputs, input and
// input-rate bounds; docs/performance.md records the figures): a cold solve at Np = 30, one
// warm-started MPC step along a closed-loop trajectory (set x0 and u_prev, solve from the
// previous solution), and cold solves from Np = 10 to 1000. The system, weights and trajectory
// are built outside the timed loops. The last argument of each benchmark is the KKT form
// (0 augmented, 1 normal equations; docs/qp.md, "KKT forms").
#include <benchmark/benchmark.h>

#include <Eigen/Eigenvalues>
#include <cmath>
#include <cstdint>
#include <random>
#include <vector>

#include "icestab/control/qp.hpp"

namespace icestab {
namespace {

using Eigen::MatrixXd;
using Eigen::VectorXd;

constexpr int kStates = 7;
constexpr int kInputs = 2;

// A fixed discrete system x+ = A x + B u with a mildly unstable mode (spectral radius 1.02, as
// a phugoid sampled at 0.1 s), Q = I, R = 0.1·I, P from the Riccati recursion run to its limit,
// inputs in ±0.3 and rates in ±0.05 per step.
LinearMpcData AircraftSizedMpc(int horizon) {
  std::mt19937 rng(20240716);
  std::normal_distribution<double> normal;
  LinearMpcData d;
  d.A = MatrixXd::NullaryExpr(kStates, kStates, [&] { return normal(rng); });
  d.A *= 1.02 / d.A.eigenvalues().cwiseAbs().maxCoeff();
  d.B = 0.1 * MatrixXd::NullaryExpr(kStates, kInputs, [&] { return normal(rng); });
  d.Q = MatrixXd::Identity(kStates, kStates);
  d.R = 0.1 * MatrixXd::Identity(kInputs, kInputs);
  MatrixXd p = d.Q;
  for (int k = 0; k < 2000; ++k) {
    const MatrixXd gain = (d.R + d.B.transpose() * p * d.B).ldlt().solve(d.B.transpose() * p * d.A);
    p = d.Q + d.A.transpose() * p * (d.A - d.B * gain);
  }
  d.P = 0.5 * (p + p.transpose());
  d.horizon = horizon;
  d.u_min = VectorXd::Constant(kInputs, -0.3);
  d.u_max = VectorXd::Constant(kInputs, 0.3);
  d.du_min = VectorXd::Constant(kInputs, -0.05);
  d.du_max = VectorXd::Constant(kInputs, 0.05);
  return d;
}

VectorXd InitialState() { return VectorXd::LinSpaced(kStates, 2.0, -1.0); }

QpOptions OptionsOfForm(int64_t form) {
  QpOptions options;
  options.kkt_form = form == 0   ? QpKktForm::kAugmented
                     : form == 1 ? QpKktForm::kNormalEquations
                                 : QpKktForm::kCondensed;
  return options;
}

void BM_MpcQpCold(benchmark::State& state) {
  const LinearMpcData d = AircraftSizedMpc(static_cast<int>(state.range(0)));
  const QpProblem problem = BuildLinearMpcQp(d, InitialState(), VectorXd::Zero(kInputs));
  QpSolver solver(OptionsOfForm(state.range(1)));
  solver.Solve(problem);  // the pattern's analysis, outside the timed loop
  for (auto _ : state) benchmark::DoNotOptimize(solver.Solve(problem).objective);
  state.counters["iterations"] = solver.result().iterations;
  state.counters["solved"] = solver.result().status == QpStatus::kSolved;
}
BENCHMARK(BM_MpcQpCold)
    ->ArgsProduct({{10, 30, 100, 300, 1000}, {0, 1}})
    ->Unit(benchmark::kMicrosecond);

// One MPC step: the state and last input of a closed-loop trajectory (made beforehand with the
// same controller), then a warm-started solve. Cycles over the trajectory's steps.
void BM_MpcStepWarm(benchmark::State& state) {
  const LinearMpcData d = AircraftSizedMpc(30);
  QpProblem problem = BuildLinearMpcQp(d, InitialState(), VectorXd::Zero(kInputs));
  QpSolver solver(OptionsOfForm(state.range(0)));
  std::vector<VectorXd> states, inputs;
  VectorXd x = InitialState(), u = VectorXd::Zero(kInputs);
  for (int k = 0; k < 100; ++k) {
    states.push_back(x);
    inputs.push_back(u);
    SetLinearMpcInitialState(d, x, u, &problem);
    const QpResult& r = solver.SolveWarm(problem);
    if (r.status != QpStatus::kSolved) state.SkipWithError("trajectory solve failed");
    u = r.z.segment(MpcInputIndex(0, kStates, kInputs), kInputs);
    x = d.A * x + d.B * u;
  }
  std::size_t k = 0;
  double iterations = 0.0, steps = 0.0;
  for (auto _ : state) {
    SetLinearMpcInitialState(d, states[k], inputs[k], &problem);
    benchmark::DoNotOptimize(solver.SolveWarm(problem).objective);
    iterations += solver.result().iterations;
    steps += 1.0;
    k = (k + 1) % states.size();
  }
  state.counters["iterations"] = iterations / steps;
}
BENCHMARK(BM_MpcStepWarm)->Arg(0)->Arg(1)->Unit(benchmark::kMicrosecond);

// The same MPC step on the QP condensed to its inputs (BuildCondensedMpcQp: 60 variables, a
// dense H, the rate rows general) in the condensed KKT form (CHOLMOD supernodal).
void BM_MpcStepWarmCondensed(benchmark::State& state) {
  const LinearMpcData d = AircraftSizedMpc(30);
  CondensedMpcQp c = BuildCondensedMpcQp(d, InitialState(), VectorXd::Zero(kInputs));
  QpSolver solver(OptionsOfForm(2));
  std::vector<VectorXd> states, inputs;
  VectorXd x = InitialState(), u = VectorXd::Zero(kInputs);
  for (int k = 0; k < 100; ++k) {
    states.push_back(x);
    inputs.push_back(u);
    SetCondensedMpcInitialState(d, x, u, &c);
    const QpResult& r = solver.SolveWarm(c.problem);
    if (r.status != QpStatus::kSolved) state.SkipWithError("trajectory solve failed");
    if (r.kkt_form != QpKktForm::kCondensed) state.SkipWithError("not the condensed form");
    u = r.z.head(kInputs);
    x = d.A * x + d.B * u;
  }
  std::size_t k = 0;
  double iterations = 0.0, steps = 0.0, factorizations = 0.0;
  for (auto _ : state) {
    SetCondensedMpcInitialState(d, states[k], inputs[k], &c);
    benchmark::DoNotOptimize(solver.SolveWarm(c.problem).objective);
    iterations += solver.result().iterations;
    factorizations += solver.result().factorizations.numeric;
    steps += 1.0;
    k = (k + 1) % states.size();
  }
  state.counters["iterations"] = iterations / steps;
  state.counters["factorizations"] = factorizations / steps;
}
BENCHMARK(BM_MpcStepWarmCondensed)->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace icestab

BENCHMARK_MAIN();
