// SPDX-License-Identifier: GPL-3.0-or-later
// ARS-LQR benchmarks (docs/performance.md): one full redesign (Jacobian + Λ + CARE + closed-loop
// eigenvalues) along a run, the warm CAREs of those redesigns alone, one 100 s closed-loop
// run at N = 3 (fig11 "full" and fig12), and the fig11 climb through Fly() with the plant
// apart from the design model (issue 13) against the same flight with defaults.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <memory>
#include <numbers>
#include <vector>

#include "icestab/campaign/dispersions.hpp"
#include "icestab/control/ars_lqr.hpp"
#include "icestab/model/trim.hpp"
#include "icestab/sim/closed_loop.hpp"
#include "icestab/sim/flight.hpp"
#include "bench_flight.hpp"

namespace icestab {
namespace {

struct Setup : bench::Flight {
  // States and times along the fig11 "full" climb, for redesigns at realistic points.
  std::vector<StateVector> states;
  std::vector<ControlVector> controls;
  std::vector<double> times;
  Setup() {
    ArsLqrController c(ArsLqrOptions{}, clean.A, clean.B);
    ClosedLoopOptions o;
    o.h_ref_m = 1800.0;
    const ClosedLoopResult r = SimulateArsLqr(ac, icing, x0, trim.u, &c, o);
    for (std::size_t i = 0; i < r.samples.size(); i += 3) {
      const TimeSample& s = r.samples[i].base;
      StateVector x;
      x << s.h, s.w, s.q, s.theta, s.u;
      states.push_back(x);
      controls.emplace_back(s.delta_e, s.delta_t);
      times.push_back(s.t);
    }
  }
};

const Setup& Get() {
  static const Setup s;
  return s;
}

// Jacobian + servo augmentation + Λ + CARE + closed-loop eigenvalues, cycling through the 334
// frozen times of a climb; warm: each CARE warm-started from the previous design, as in a run.
void RedesignAlongClimb(benchmark::State& state, bool warm) {
  const Setup& s = Get();
  ArsLqrOptions o;
  o.warm_start = warm;
  ArsLqrController c(o, s.clean.A, s.clean.B);
  std::size_t i = 0;
  Linearization lin;
  for (auto _ : state) {
    Linearize(s.ac, s.icing.At(s.times[i]), s.states[i], s.controls[i], &lin);
    const bool ok = c.Redesign(lin.A, lin.B);
    benchmark::DoNotOptimize(ok);
    i = (i + 1) % s.states.size();
  }
}
void BM_FullRedesignAlongClimb(benchmark::State& state) { RedesignAlongClimb(state, true); }
BENCHMARK(BM_FullRedesignAlongClimb);
void BM_FullRedesignCold(benchmark::State& state) { RedesignAlongClimb(state, false); }
BENCHMARK(BM_FullRedesignCold);

// The CAREs of those redesigns by themselves: (Ā_i + Λ_i·I, B̄_i, Q, R) of the 334 frozen times,
// in order, each from the controller's extrapolated warm start K0_i = 3K_{i−1} − 3K_{i−2} +
// K_{i−3} (ArsLqrOptions::warm_start_extrapolation = 2) and the solver state (balancing, shift
// hints) the previous frozen time left — a warm solve as a run makes it, against BM_CareWarm's
// synthetic 1 % step from an unextrapolated gain (riccati_bench).
struct ClimbCares {
  std::vector<LoopMatrix> A;
  std::vector<LoopInputMatrix> B;
  std::vector<LoopGainMatrix> K0;
  LoopMatrix Q;
  Eigen::MatrixXd R;
  ClimbCares() {
    const Setup& s = Get();
    ArsLqrController c(ArsLqrOptions{}, s.clean.A, s.clean.B);
    Linearization lin;
    std::vector<LoopGainMatrix> K;
    for (std::size_t i = 0; i < s.states.size(); ++i) {
      Linearize(s.ac, s.icing.At(s.times[i]), s.states[i], s.controls[i], &lin);
      c.Redesign(lin.A, lin.B);
      const LoopDesign& d = c.design(kLoopFull);
      LoopMatrix shifted = d.Abar;
      shifted.diagonal().array() += d.lambda;
      A.push_back(shifted);
      B.push_back(d.Bbar);
      K.push_back(d.K);
      Q = d.Q;
      R = d.R;
    }
    K0.resize(K.size());
    for (std::size_t i = 3; i < K.size(); ++i) K0[i] = 3.0 * K[i - 1] - 3.0 * K[i - 2] + K[i - 3];
  }
};

void BM_CareWarmAlongClimb(benchmark::State& state) {
  static const ClimbCares cares;
  const std::size_t n = cares.A.size();
  CareSolver solver;
  std::size_t i = n;
  int warm = 0, solves = 0;
  for (auto _ : state) {
    if (i == n) {  // (re)start: a cold solve and two warm ones, untimed, fill the history
      solver.Solve(cares.A[0], cares.B[0], cares.Q, cares.R);
      for (i = 1; i < 3; ++i)
        solver.SolveWarm(cares.A[i], cares.B[i], cares.Q, cares.R, solver.result().K);
    }
    const auto start = std::chrono::steady_clock::now();
    const CareResult& r = solver.SolveWarm(cares.A[i], cares.B[i], cares.Q, cares.R, cares.K0[i]);
    benchmark::DoNotOptimize(r.P.data());
    const auto stop = std::chrono::steady_clock::now();
    state.SetIterationTime(std::chrono::duration<double>(stop - start).count());
    warm += r.ok() && r.path == CarePath::kWarm;
    ++solves;
    ++i;
  }
  state.counters["warm_share"] = solves > 0 ? static_cast<double>(warm) / solves : 0.0;
}
BENCHMARK(BM_CareWarmAlongClimb)->UseManualTime();

void RunClosedLoop(benchmark::State& state, double h_ref, bool record) {
  const Setup& s = Get();
  ClosedLoopOptions o;
  o.h_ref_m = h_ref;
  o.steps = static_cast<int>(state.range(0));
  o.record_time_series = record;
  o.record_frozen = record;
  for (auto _ : state) {
    ArsLqrController c(ArsLqrOptions{}, s.clean.A, s.clean.B);
    const ClosedLoopResult r = SimulateArsLqr(s.ac, s.icing, s.x0, s.trim.u, &c, o);
    benchmark::DoNotOptimize(r.summary.cost_J);
  }
}

void BM_ClosedLoop100sClimb(benchmark::State& state) { RunClosedLoop(state, 1800.0, true); }
BENCHMARK(BM_ClosedLoop100sClimb)->Arg(3)->Arg(1)->Arg(10)->Unit(benchmark::kMillisecond);
void BM_ClosedLoop100sCruise(benchmark::State& state) { RunClosedLoop(state, 1713.0, true); }
BENCHMARK(BM_ClosedLoop100sCruise)->Arg(3)->Unit(benchmark::kMillisecond);
void BM_ClosedLoop100sClimbNoRecords(benchmark::State& state) {
  RunClosedLoop(state, 1800.0, false);
}
BENCHMARK(BM_ClosedLoop100sClimbNoRecords)->Arg(3)->Unit(benchmark::kMillisecond);

// The fig11 "full" climb (κ = 3, N = 3, time series and frozen records kept) as a FlightSpec:
// Fly() validates, trims, builds the controller and flies, like every campaign run.
FlightSpec ClimbSpec() {
  FlightSpec f;
  f.aircraft = std::make_shared<const Aircraft>(Get().ac);
  f.icing.kappa = 3.0;
  f.loop.h_ref_m = 1800.0;
  f.controller = ArsLqrSpec{};
  return f;
}

// The effects of issue 13, one bit each (docs/performance.md): the design model's ice estimated
// (κ̂ = 0.5κ, 10 s late) on the nominal aircraft; the plant dispersed (aero σ 10 % and ΔC
// ±30 %, the draws of campaigns/robustness/dispersions.toml's initial condition 0, seed 13);
// actuators (τ_e 0.05 s, 30 deg/s; τ_t 1 s, 0.5 /s); sensor noise (that campaign's values);
// moderate Dryden turbulence.
enum Effect : int {
  kEstimatedIce = 1,
  kDispersions = 2,
  kActuators = 4,
  kSensorNoise = 8,
  kTurbulence = 16,
  kAllEffects = 31,
};

FlightSpec ClimbSpecWith(int effects) {
  FlightSpec f = ClimbSpec();
  constexpr double kDeg = std::numbers::pi / 180.0;
  if (effects & kEstimatedIce) {
    auto& a = std::get<ArsLqrSpec>(f.controller);
    a.design_model.ice = DesignIce::kEstimated;
    a.design_model.kappa_factor = 0.5;
    a.design_model.delay_s = 10.0;
  }
  if (effects & kDispersions) {
    DispersionSpec d;
    d.law(DispersionGroup::kAero) = {DispersionLaw::Kind::kNormal, 0.10, 0.0};
    d.law(DispersionGroup::kIceDelta) = {DispersionLaw::Kind::kUniform, 0.0, 0.30};
    f.plant.dispersion = DrawDispersion(d, 13, 0);
  }
  if (effects & kActuators) {
    f.plant.actuators.elevator = {0.05, 30.0 * kDeg};
    f.plant.actuators.throttle = {1.0, 0.5};
  }
  if (effects & kSensorNoise) {
    f.plant.sensors.sigma << 0.5, 0.1, 0.05 * kDeg, 0.1 * kDeg, 0.2;       // h, w, q, θ, u
    f.plant.sensors.rate_sigma << 0.1, 0.2, 0.5 * kDeg, 0.05 * kDeg, 0.1;  // their rates
  }
  if (effects & kTurbulence) {
    f.plant.turbulence.enabled = true;
    f.plant.turbulence.intensity = TurbulenceIntensity::kModerate;
  }
  f.plant.noise_seed = NoiseSeed(13, 0);
  return f;
}

// Flies the spec; counters: the share of warm CARE solves, refinement steps per solve, the
// largest RK4 sub-step count, the redesigns whose Λ differs from the previous one's by more
// than 0.1 and the servo cost Σ dt·(z̄'Qz̄ + μ'Rμ) (where a flight's own behaviour, not a
// feature's per-step cost, moves the time).
void FlyClimb(benchmark::State& state, const FlightSpec& spec) {
  FlightResult r;
  for (auto _ : state) {
    r = Fly(spec);
    benchmark::DoNotOptimize(r.loop.summary.cost_J);
  }
  if (r.status != FlightStatus::kOk) state.SkipWithError(r.message.c_str());
  int warm = 0, steps = 0, jumps = 0;
  double last_lambda = std::numeric_limits<double>::quiet_NaN();
  for (const FrozenRecord& f : r.loop.frozen) {
    warm += f.design.care_path == CarePath::kWarm;
    steps += f.design.newton_iterations;
    if (f.loop != 0) continue;
    jumps += std::abs(f.design.lambda - last_lambda) > 0.1;
    last_lambda = f.design.lambda;
  }
  const double n = std::max<std::size_t>(r.loop.frozen.size(), 1);
  state.counters["warm_share"] = warm / n;
  state.counters["care_steps"] = steps / n;
  state.counters["max_substeps"] = r.loop.summary.max_substeps_used;
  state.counters["lambda_jumps"] = jumps;
  state.counters["cost_lqr"] = r.loop.summary.cost_lqr;
}

// The baseline: Fly() with defaults (the plant is the design model); against
// BM_ClosedLoop100sClimb/3 it adds Fly's validation and trim.
void BM_Fly100sClimbDefaults(benchmark::State& state) {
  static const FlightSpec spec = ClimbSpecWith(0);
  FlyClimb(state, spec);
}
BENCHMARK(BM_Fly100sClimbDefaults)->Unit(benchmark::kMillisecond);
// Everything on (issue 13's acceptance: ≤ 1.5× the baseline).
void BM_Fly100sClimbAllOn(benchmark::State& state) {
  static const FlightSpec spec = ClimbSpecWith(kAllEffects);
  FlyClimb(state, spec);
}
BENCHMARK(BM_Fly100sClimbAllOn)->Unit(benchmark::kMillisecond);
// The baseline with the margins of the loop as flown at every redesign (issue 14:
// analysis.margins, which the paper's scenario files switch on).
void BM_Fly100sClimbMargins(benchmark::State& state) {
  static const FlightSpec spec = [] {
    FlightSpec f = ClimbSpecWith(0);
    f.loop.margins = true;
    return f;
  }();
  FlyClimb(state, spec);
}
BENCHMARK(BM_Fly100sClimbMargins)->Unit(benchmark::kMillisecond);
// The baseline with the time-varying analysis (issue 15: analysis.ltv; ≤ 10 ms added): Φ along
// the run with the flight's RK4 stages, the windows and the certificate.
void BM_Fly100sClimbLtv(benchmark::State& state) {
  static const FlightSpec spec = [] {
    FlightSpec f = ClimbSpecWith(0);
    f.loop.ltv = true;
    return f;
  }();
  FlyClimb(state, spec);
}
BENCHMARK(BM_Fly100sClimbLtv)->Unit(benchmark::kMillisecond);
// One effect at a time (the Effect bit as the argument), to see where the time goes.
void BM_Fly100sClimbEffect(benchmark::State& state) {
  const FlightSpec spec = ClimbSpecWith(static_cast<int>(state.range(0)));
  FlyClimb(state, spec);
}
BENCHMARK(BM_Fly100sClimbEffect)
    ->Arg(kEstimatedIce)
    ->Arg(kDispersions)
    ->Arg(kActuators)
    ->Arg(kSensorNoise)
    ->Arg(kTurbulence)
    ->Arg(kAllEffects & ~kTurbulence)
    ->Arg(kAllEffects & ~kActuators)
    ->Arg(kAllEffects & ~kEstimatedIce)
    ->Arg(kAllEffects & ~kDispersions)
    ->Arg(kAllEffects & ~kSensorNoise)
    ->Arg(kActuators | kSensorNoise)
    ->Arg(kActuators | kTurbulence)
    ->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace icestab

BENCHMARK_MAIN();
