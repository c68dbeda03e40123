// SPDX-License-Identifier: GPL-3.0-or-later
// Robustness margins of one frozen-time ARS-LQR design (docs/margins.md): the full-structure
// design of the paper's climb at κ = 3 (fully grown ice), its loop assembled around the
// design model and analysed. Argument 0: both channels' loop-at-a-time margins; 1: the whole
// set with the disk margins. The design is made outside the timed loop; the assembly is timed
// with the analysis (it is part of the per-design cost).
// BM_MarginsDiscrete: AN-NDI's sampled loop (docs/controller.md, "AN-NDI margins") at one
// sample of the same climb (κ = 3 grown, paper_climb, adapting, weights non-zero): the held
// law's Jacobian, the hold of plant + observer, the loop, and ComputeDiscrete; argument as
// for BM_Margins. Everything up to the controller's sample is made outside the timed loop.
#include <benchmark/benchmark.h>

#include "../bench_flight.hpp"
#include "icestab/control/an_ndi.hpp"
#include "icestab/control/ars_lqr.hpp"
#include "icestab/control/margins.hpp"

namespace icestab {
namespace {

struct Design {
  Linearization plant;
  LoopDesign loop;
};

Design MakeDesign() {
  const bench::Flight f;
  Design d;
  Linearize(f.ac, f.icing.AtFraction(1.0), f.trim.x, f.trim.u, &d.plant);
  ArsLqrController c(ArsLqrOptions{}, f.clean.A, f.clean.B);
  c.Redesign(d.plant.A, d.plant.B);
  d.loop = c.design(kLoopFull);
  return d;
}

void BM_Margins(benchmark::State& state) {
  const Design d = MakeDesign();
  MarginOptions options;
  options.disk_margins = state.range(0) != 0;
  MarginAnalyzer analyzer(options);
  LoopTransfer loop;
  for (auto _ : state) {
    ArsLqrLoop(ServoStructure::kFull, std::span(&d.loop, 1), d.plant.A, d.plant.B,
               XdotSignal::kMeasured, &loop);
    const LoopMargins& m = analyzer.Compute(loop);
    benchmark::DoNotOptimize(m.e.pm_deg);
  }
}
BENCHMARK(BM_Margins)->Arg(0)->Arg(1);

void BM_MarginsDiscrete(benchmark::State& state) {
  const bench::Flight f;
  AnNdiController c(f.ac, PaperClimbAnNdi(), f.trim.x);
  StateVector x = f.trim.x;
  ControlVector u = f.trim.u, u_prev = u;
  for (int k = 0; k < 5; ++k) {  // a few samples so that the statistics have a spread
    x[kW] = f.trim.x[kW] + 0.1 * k;
    u_prev = u;
    c.Sample(x, u_prev, 1800.0, f.trim.x[kU], &u);
  }
  c.state().w.setConstant(0.2);
  Linearization plant;
  Linearize(f.ac, f.icing.AtFraction(1.0), x, u, &plant);
  MarginOptions options;
  options.disk_margins = state.range(0) != 0;
  MarginAnalyzer analyzer(options);
  LoopTransfer loop;
  for (auto _ : state) {
    AnNdiLawJacobian J;
    c.LawJacobian(x, c.state().x_a, u_prev, 1800.0, f.trim.x[kU], &J);
    Linearization nominal;
    Linearize(f.ac, f.ac.aero, x, J.u, &nominal);
    AnNdiSampledLoop(plant, nominal, J, c.options(), {0.0, 0.0}, 0.1, &loop);
    const LoopMargins& m = analyzer.ComputeDiscrete(loop, 0.1);
    if (m.status != MarginStatus::kOk) state.SkipWithError("margins failed");
    benchmark::DoNotOptimize(m.e.pm_deg);
  }
}
BENCHMARK(BM_MarginsDiscrete)->Arg(0)->Arg(1);

}  // namespace
}  // namespace icestab

BENCHMARK_MAIN();
