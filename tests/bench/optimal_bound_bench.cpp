// SPDX-License-Identifier: GPL-3.0-or-later
// The optimal-cost bound of a 100 s climb (docs/performance.md, "Optimal-cost bound"): the
// SQP of campaigns/paper/fig11_climb.toml's `full` run (ARS-LQR, κ = 3, 1000 steps of 0.1 s)
// from that run's charged controls, the flight itself flown once before timing. Counters: the
// QPs (SQP iterations) and interior-point iterations of one bound, and its J/J*.
#include <benchmark/benchmark.h>

#include <filesystem>
#include <stdexcept>

#include "icestab/campaign/scenario.hpp"
#include "icestab/sim/flight.hpp"
#include "icestab/sim/optimal_bound.hpp"

namespace icestab {
namespace {

void BM_OptimalBound100sClimb(benchmark::State& state) {
  const ScenarioFile f =
      LoadScenarioFile(std::filesystem::path(ICESTAB_SOURCE_DIR) / "campaigns/paper/fig11_climb.toml");
  FlightSpec spec;
  for (const FlightSpec& s : f.scenarios) {
    if (s.name == "full") spec = s;
  }
  spec.loop.optimal_bound = true;
  spec.loop.margins = spec.loop.ltv = false;
  const FlightResult flown = Fly(spec);
  if (flown.loop.charged_controls.size() != 1000) throw std::runtime_error("the climb did not fly 100 s");
  const Aircraft& ac = *spec.aircraft;  // no dispersions in fig11: the plant's aircraft
  const IcingModel icing(ac, spec.icing);
  const PlantInstance plant = MakePlant(ac, icing, flown.trim.x, spec.plant);
  SqpResult r;
  for (auto _ : state) {
    r = SolveRunBound(plant, flown.trim.x, flown.trim.u, spec.loop, 1, flown.loop.charged_controls);
    benchmark::DoNotOptimize(r.x.data());
    benchmark::ClobberMemory();
  }
  state.counters["qps"] = r.iterations;
  state.counters["ipm_iterations"] = r.qp_iterations;
  state.counters["J_over_Jstar"] = flown.loop.summary.cost_J / r.cost;
  state.counters["kkt"] = r.kkt_residual;
  state.counters["solved"] = r.status == SqpStatus::kSolved ? 1 : 0;
}
BENCHMARK(BM_OptimalBound100sClimb)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace icestab

BENCHMARK_MAIN();
