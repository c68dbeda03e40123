// SPDX-License-Identifier: GPL-3.0-or-later
// The optimal-cost bound (analysis.optimal_bound, docs/controller.md "Optimal-cost bound") on
// the paper's flights: J* ≤ J of the run for ARS-LQR, AN-NDI and LTV-MPC on the fig11 climb
// and the fig12 cruise and on the fig13 campaign's initial conditions (a few for every
// controller, all 100 for ARS-LQR), with the KKT residual ≤ 1e-6 wherever the status is
// `solved`, and solved in every fig13 run.
#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <limits>
#include <thread>
#include <vector>
#include <filesystem>
#include <fstream>
#include <string>

#include <gtest/gtest.h>

#include "icestab/campaign/campaign.hpp"
#include "icestab/campaign/scenario.hpp"
#include "icestab/common/input_error.hpp"
#include "icestab/sim/flight.hpp"
#include "support/temp_dir.hpp"

namespace icestab {
namespace {

namespace fs = std::filesystem;
const fs::path kPaper = fs::path(ICESTAB_SOURCE_DIR) / "campaigns" / "paper";

// Flies `spec` with the bound and checks J* ≤ J (to J's rounding: the AN-NDI start is the run's
// own trajectory, recomputed) and the KKT residual of a solved bound (and that it is solved,
// if required).
// `spec` with the bound on and the other analyses and records off.
FlightSpec WithTheBoundOnly(FlightSpec spec) {
  spec.loop.optimal_bound = true;
  spec.loop.record_time_series = false;
  spec.loop.record_frozen = false;
  spec.loop.margins = false;
  spec.loop.ltv = false;
  return spec;
}

void ExpectBoundBelowTheRun(const FlightSpec& spec, const std::string& label,
                            bool require_solved = false) {
  const FlightResult r = Fly(WithTheBoundOnly(spec));
  const ClosedLoopSummary& m = r.loop.summary;
  SCOPED_TRACE(label + ": run " + std::string(ToString(r.status)) + " (" + r.message +
               "), J = " + std::to_string(m.cost_J) + ", J* = " +
               std::to_string(m.optimal_cost_J) + ", status " + m.optimal_status + ", KKT " +
               std::to_string(m.optimal_kkt_residual));
  ASSERT_TRUE(std::isfinite(m.optimal_cost_J));
  EXPECT_LE(m.optimal_cost_J, m.cost_J * (1.0 + 1e-12));
  EXPECT_GT(m.optimal_cost_J, 0.0);
  EXPECT_TRUE(m.optimal_status == "solved" || m.optimal_status == "line_search_failed" ||
              m.optimal_status == "max_iterations");
  if (require_solved) {
    EXPECT_EQ(m.optimal_status, "solved");
  }
  if (m.optimal_status == "solved") {
    EXPECT_LE(m.optimal_kkt_residual, 1e-6);
  }
  std::printf("[ bound    ] %-28s J = %12.6g  J* = %12.6g  J/J* = %7.4f  %s KKT %.2e\n",
              label.c_str(), m.cost_J, m.optimal_cost_J, m.cost_J / m.optimal_cost_J,
              m.optimal_status.c_str(), m.optimal_kkt_residual);
}

const FlightSpec& Find(const ScenarioFile& f, const std::string& name) {
  for (const FlightSpec& s : f.scenarios) {
    if (s.name == name) return s;
  }
  throw std::runtime_error("no scenario " + name);
}

// The scenario's flight with LTV-MPC on ARS-LQR's design (the full structure and its weights).
FlightSpec AsLtvMpc(const FlightSpec& ars) {
  FlightSpec f = ars;
  const ArsLqrSpec& a = std::get<ArsLqrSpec>(ars.controller);
  LtvMpcSpec m;
  m.design = a.options;
  m.weights_preset = a.weights_preset;
  m.design_model = a.design_model;
  f.controller = m;
  return f;
}

TEST(OptimalBoundCampaign, Fig11ClimbEveryControllerIsAboveTheBound) {
  const ScenarioFile f = LoadScenarioFile(kPaper / "fig11_climb.toml");
  for (const FlightSpec& s : f.scenarios) ExpectBoundBelowTheRun(s, "fig11 " + s.name);
  ExpectBoundBelowTheRun(AsLtvMpc(Find(f, "full")), "fig11 ltv_mpc");
}

TEST(OptimalBoundCampaign, Fig12CruiseEveryControllerIsAboveTheBound) {
  const ScenarioFile f = LoadScenarioFile(kPaper / "fig12_cruise.toml");
  for (const FlightSpec& s : f.scenarios) ExpectBoundBelowTheRun(s, "fig12 " + s.name);
  ExpectBoundBelowTheRun(AsLtvMpc(Find(f, "full")), "fig12 ltv_mpc");
}

TEST(OptimalBoundCampaign, Fig13InitialConditionsAreAboveTheBound) {
  const Campaign c = LoadCampaign(kPaper / "fig13_eigenvalues.toml");
  // Two of the 100 initial conditions (the full campaign: docs/validation.md), the first also
  // flown by LTV-MPC.
  for (const std::int64_t id : {std::int64_t{0}, std::int64_t{50}}) {
    const FlightSpec spec = FlightForRun(c, DescribeRun(c, id));
    ExpectBoundBelowTheRun(spec, "fig13 run " + std::to_string(id));
    if (id == 0) ExpectBoundBelowTheRun(AsLtvMpc(spec), "fig13 run 0 ltv_mpc");
  }
}

// Initial conditions whose bound Gauss–Newton alone left at the 100-QP limit (KKT 2.2e-3 for
// run 37, 2.6e-6 for run 4, at b4f8a4d): with the dynamics' curvature, solved to ≤ 1e-6.
TEST(OptimalBoundCampaign, Fig13HardInitialConditionsReachTheKktTolerance) {
  const Campaign c = LoadCampaign(kPaper / "fig13_eigenvalues.toml");
  for (const std::int64_t id : {std::int64_t{37}, std::int64_t{4}}) {
    const FlightSpec spec = FlightForRun(c, DescribeRun(c, id));
    ExpectBoundBelowTheRun(spec, "fig13 run " + std::to_string(id), /*require_solved=*/true);
  }
}

// The whole fig13 campaign (100 initial conditions, κ = 3, N = 3): J* ≤ J and the bound solved
// to KKT ≤ 1e-6 in every run (docs/validation.md; ~75 s of CPU, on two threads).
TEST(OptimalBoundCampaign, Fig13WholeCampaignIsAboveTheBoundAndSolved) {
  const Campaign c = LoadCampaign(kPaper / "fig13_eigenvalues.toml");
  constexpr int kRuns = 100;
  std::vector<ClosedLoopSummary> summaries(kRuns);
  std::vector<std::string> statuses(kRuns);
  std::atomic<int> next{0};
  auto worker = [&] {
    for (int id = next++; id < kRuns; id = next++) {
      const FlightResult r = Fly(WithTheBoundOnly(FlightForRun(c, DescribeRun(c, id))));
      summaries[id] = r.loop.summary;
      statuses[id] = std::string(ToString(r.status));
    }
  };
  std::thread other(worker);
  worker();
  other.join();
  double worst_kkt = 0.0, smallest_ratio = std::numeric_limits<double>::infinity();
  for (int id = 0; id < kRuns; ++id) {
    const ClosedLoopSummary& m = summaries[id];
    SCOPED_TRACE("run " + std::to_string(id) + " (" + statuses[id] + "): J = " +
                 std::to_string(m.cost_J) + ", J* = " + std::to_string(m.optimal_cost_J) +
                 ", " + m.optimal_status + ", KKT " + std::to_string(m.optimal_kkt_residual));
    EXPECT_EQ(statuses[id], "ok");
    EXPECT_EQ(m.optimal_status, "solved");
    EXPECT_LE(m.optimal_kkt_residual, 1e-6);
    EXPECT_LE(m.optimal_cost_J, m.cost_J * (1.0 + 1e-12));
    worst_kkt = std::max(worst_kkt, m.optimal_kkt_residual);
    smallest_ratio = std::min(smallest_ratio, m.cost_J / m.optimal_cost_J);
  }
  std::printf("[ bound    ] fig13, %d runs: worst KKT %.3g, smallest J/J* %.4g\n", kRuns, worst_kkt,
              smallest_ratio);
}

}  // namespace
}  // namespace icestab
