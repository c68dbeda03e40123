// SPDX-License-Identifier: GPL-3.0-or-later
// ARS-LQR benchmarks (docs/performance.md): one full redesign (Jacobian + Λ + CARE + closed-loop
// eigenvalues) along a run, and one 100 s closed-loop run at N = 3 (fig11 "full" and fig12).
#include <benchmark/benchmark.h>

#include <vector>

#include "icestab/control/ars_lqr.hpp"
#include "icestab/model/trim.hpp"
#include "icestab/sim/closed_loop.hpp"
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

}  // namespace
}  // namespace icestab

BENCHMARK_MAIN();
