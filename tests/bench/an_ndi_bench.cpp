// SPDX-License-Identifier: GPL-3.0-or-later
// AN-NDI benchmarks (docs/performance.md): one controller sample (statistics, k-means, Φ,
// cascade, Eq. 31), the adaptive-state rates of one RK4 stage, and 100 s closed-loop runs on
// the fig11 climb and the fig12 cruise at κ = 3 — beside the ARS-LQR run of the same flight,
// measured in the same program; the climb again with the sampled loop's margins at every
// sample (analysis.margins, docs/controller.md).
#include <benchmark/benchmark.h>

#include "icestab/control/an_ndi.hpp"
#include "icestab/control/ars_lqr.hpp"
#include "icestab/model/trim.hpp"
#include "icestab/sim/an_ndi_loop.hpp"
#include "icestab/sim/closed_loop.hpp"
#include "bench_flight.hpp"

namespace icestab {
namespace {

using Setup = bench::Flight;

const Setup& S() {
  static const Setup s;
  return s;
}

void BM_AnNdiSample(benchmark::State& state) {
  const Setup& s = S();
  AnNdiController c(s.ac, AnNdiOptions{}, s.trim.x);
  StateVector x = s.trim.x;
  ControlVector u = s.trim.u;
  int k = 0;
  for (auto _ : state) {
    x[kH] = s.trim.x[kH] + 0.01 * (k++ % 100);  // keep the statistics moving
    benchmark::DoNotOptimize(c.Sample(x, u, 1800.0, 57.25, &u));
  }
}
BENCHMARK(BM_AnNdiSample);

void BM_AnNdiRates(benchmark::State& state) {
  const Setup& s = S();
  AnNdiController c(s.ac, AnNdiOptions{}, s.trim.x);
  ControlVector u;
  c.Sample(s.trim.x, s.trim.u, 1800.0, 57.25, &u);
  for (auto _ : state) benchmark::DoNotOptimize(c.Rates(s.trim.x, u, c.state()));
}
BENCHMARK(BM_AnNdiRates);

void BM_AnNdi100s(benchmark::State& state) {
  const Setup& s = S();
  const bool climb = state.range(0) == 1;
  ClosedLoopOptions o;
  o.h_ref_m = climb ? 1800.0 : s.trim.x[kH];
  o.record_time_series = state.range(1) == 1;
  const AnNdiOptions c = climb ? PaperClimbAnNdi() : PaperCruiseAnNdi();
  for (auto _ : state) {
    const AnNdiResult r = SimulateAnNdi(s.ac, s.icing, s.x0, s.trim.u, c, o);
    if (r.loop.summary.status != FlightStatus::kOk) state.SkipWithError("run failed");
    benchmark::DoNotOptimize(r.loop.summary.cost_J);
  }
}
// Args: {climb (1) or cruise (0), records on (1) or off (0)}.
BENCHMARK(BM_AnNdi100s)->Args({1, 1})->Args({0, 1})->Args({1, 0})->Unit(benchmark::kMillisecond);

void BM_AnNdi100sClimbMargins(benchmark::State& state) {
  const Setup& s = S();
  ClosedLoopOptions o;
  o.h_ref_m = 1800.0;
  o.margins = true;
  for (auto _ : state) {
    const AnNdiResult r = SimulateAnNdi(s.ac, s.icing, s.x0, s.trim.u, PaperClimbAnNdi(), o);
    if (r.loop.summary.status != FlightStatus::kOk || r.loop.summary.margin_failures != 0) {
      state.SkipWithError("run failed");
    }
    benchmark::DoNotOptimize(r.loop.summary.min_pm_deg);
  }
}
BENCHMARK(BM_AnNdi100sClimbMargins)->Unit(benchmark::kMillisecond);

void BM_ArsLqr100sClimbBeside(benchmark::State& state) {
  const Setup& s = S();
  ClosedLoopOptions o;
  o.h_ref_m = 1800.0;
  for (auto _ : state) {
    ArsLqrController c(ArsLqrOptions{}, s.clean.A, s.clean.B);
    const ClosedLoopResult r = SimulateArsLqr(s.ac, s.icing, s.x0, s.trim.u, &c, o);
    if (r.summary.status != FlightStatus::kOk) state.SkipWithError("run failed");
    benchmark::DoNotOptimize(r.summary.cost_J);
  }
}
BENCHMARK(BM_ArsLqr100sClimbBeside)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace icestab

BENCHMARK_MAIN();
