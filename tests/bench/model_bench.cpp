// SPDX-License-Identifier: GPL-3.0-or-later
// Model benchmarks (docs/performance.md): one derivative, one exact Jacobian, one 100 s
// open-loop run at 0.1 s (1,000 RK4 steps). Inputs are built outside the timed loops.
#include <benchmark/benchmark.h>

#include "icestab/model/aircraft.hpp"
#include "icestab/model/dynamics.hpp"
#include "icestab/model/icing.hpp"
#include "icestab/model/trim.hpp"
#include "icestab/sim/open_loop.hpp"

namespace icestab {
namespace {

struct Setup {
  Aircraft ac = LoadAircraft(ICESTAB_SOURCE_DIR "/campaigns/aircraft/twin_otter.toml");
  TrimResult trim = Trim(ac, ac.aero, TrimOptions{});
  IcingSchedule schedule = [] {
    IcingSchedule s;
    s.kappa = 3.0;
    return s;
  }();
  IcingModel icing{ac, schedule};
};

const Setup& Get() {
  static const Setup s;
  return s;
}

void BM_Derivative(benchmark::State& state) {
  const Setup& s = Get();
  const AeroCoefficients c = s.icing.At(50.0);
  StateVector x = s.trim.x;
  for (auto _ : state) {
    benchmark::DoNotOptimize(x);
    StateVector f = LongitudinalDerivative<double>(s.ac, c, x, s.trim.u);
    benchmark::DoNotOptimize(f);
  }
}
BENCHMARK(BM_Derivative);

void BM_ExactJacobian(benchmark::State& state) {
  const Setup& s = Get();
  const AeroCoefficients c = s.icing.At(50.0);
  StateVector x = s.trim.x;
  Linearization lin;
  for (auto _ : state) {
    benchmark::DoNotOptimize(x);
    Linearize(s.ac, c, x, s.trim.u, &lin);
    benchmark::DoNotOptimize(lin);
  }
}
BENCHMARK(BM_ExactJacobian);

void BM_Rk4Step(benchmark::State& state) {
  const Setup& s = Get();
  FullState x;
  x << s.trim.x, 0.0;
  double t = 0.0;
  for (auto _ : state) {
    StepHeldControls(s.ac, s.icing, t, 0.1, s.trim.u, &x);
    benchmark::DoNotOptimize(x);
  }
}
BENCHMARK(BM_Rk4Step);

// 100 s at 0.1 s, controls held, kappa = 3 ice, recording 1,001 samples.
void BM_OpenLoopRun100s(benchmark::State& state) {
  const Setup& s = Get();
  FullState x0;
  x0 << s.trim.x, 0.0;
  const SimulationOptions options;
  for (auto _ : state) {
    OpenLoopResult r = SimulateOpenLoop(s.ac, s.icing, x0, s.trim.u, options);
    benchmark::DoNotOptimize(r.samples.data());
  }
}
BENCHMARK(BM_OpenLoopRun100s)->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace icestab

BENCHMARK_MAIN();
