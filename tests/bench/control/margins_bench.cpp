// SPDX-License-Identifier: GPL-3.0-or-later
// Robustness margins of one frozen-time ARS-LQR design (docs/margins.md): the full-structure
// design of the paper's climb at κ = 3 (fully grown ice), its loop assembled around the
// design model and analysed. Argument 0: both channels' loop-at-a-time margins; 1: the whole
// set with the disk margins. The design is made outside the timed loop; the assembly is timed
// with the analysis (it is part of the per-design cost).
#include <benchmark/benchmark.h>

#include "../bench_flight.hpp"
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

}  // namespace
}  // namespace icestab

BENCHMARK_MAIN();
