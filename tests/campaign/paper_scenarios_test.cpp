// SPDX-License-Identifier: GPL-3.0-or-later
// The paper's closed-loop scenarios (campaigns/paper/fig11_climb.toml, fig12_cruise.toml,
// table9_steps.toml) against the acceptance numbers, and the certificate of every
// frozen-time design (Fig. 13's claim).
#include <algorithm>
#include <complex>
#include <vector>
#include <cmath>
#include <filesystem>
#include <sstream>
#include <fstream>

#include <gtest/gtest.h>

#include "support/temp_dir.hpp"

#include "icestab/campaign/scenario.hpp"
#include "icestab/campaign/scenario_outputs.hpp"

namespace icestab {
namespace {

namespace fs = std::filesystem;
const fs::path kPaper = fs::path(ICESTAB_SOURCE_DIR) / "campaigns" / "paper";

// Every CARE of a run: relative residual ≤ 1e-12, and Re λ(Ā − B̄K̄) < −Λ ≤ 0.
void ExpectEveryDesignCertified(const ClosedLoopResult& r) {
  ASSERT_FALSE(r.frozen.empty());
  for (const FrozenRecord& f : r.frozen) {
    const LoopDesign& d = f.design;
    ASSERT_LE(d.care_residual, 1e-12) << "t = " << f.t;
    ASSERT_GE(d.lambda, 0.0);
    for (int i = 0; i < d.eig_closed.size(); ++i) {
      ASSERT_LT(d.eig_closed[i].real(), -d.lambda) << "t = " << f.t << " loop " << f.loop;
    }
  }
}

const FlightSpec& Find(const ScenarioFile& f, const std::string& name) {
  for (const FlightSpec& s : f.scenarios) {
    if (s.name == name) return s;
  }
  throw std::runtime_error("no scenario " + name);
}

TEST(PaperScenarios, Fig12CruiseHoldsAltitudeAndSpeedUnderSevereIce) {
  const ScenarioFile f = LoadScenarioFile(kPaper / "fig12_cruise.toml");
  const FlightResult o = Fly(Find(f, "full"));
  ASSERT_EQ(ToString(o.status), "ok") << o.message;
  const ClosedLoopSummary& m = o.loop.summary;
  EXPECT_LE(m.max_abs_h_err_m, 2.0);
  EXPECT_LE(m.max_abs_u_err_mps, 0.3);
  EXPECT_EQ(m.saturated_steps, 0);
  EXPECT_GT(m.lambda_max, 0.3);  // Λ grows with the ice (κ = 3 at 100 s)
  ExpectEveryDesignCertified(o.loop);
}

TEST(PaperScenarios, Fig11FullStructureClimbsWithinTheLimits) {
  const ScenarioFile f = LoadScenarioFile(kPaper / "fig11_climb.toml");
  const FlightResult o = Fly(Find(f, "full"));
  ASSERT_EQ(ToString(o.status), "ok") << o.message;
  const ClosedLoopSummary& m = o.loop.summary;
  double h_at_30 = 0.0;
  for (const ClosedLoopSample& s : o.loop.samples) {
    if (std::abs(s.base.t - 30.0) < 1e-9) h_at_30 = s.base.h;
  }
  EXPECT_GE(h_at_30, 1790.0);
  EXPECT_LE(m.max_climb_rate_mps, 8.0);  // the Twin Otter's limit (paper §4)
  EXPECT_LE(std::abs(m.final_h_err_m), 0.5);
  EXPECT_LE(m.max_abs_u_err_mps, 2.5);
  EXPECT_EQ(m.saturated_steps, 0);
  ExpectEveryDesignCertified(o.loop);
}

TEST(PaperScenarios, Fig11SequentialStructureWithTunedWeightsReachesAndHolds1800m) {
  const ScenarioFile f = LoadScenarioFile(kPaper / "fig11_climb.toml");
  const FlightResult o = Fly(Find(f, "sequential_tuned"));
  ASSERT_EQ(ToString(o.status), "ok") << o.message;
  const ClosedLoopSummary& m = o.loop.summary;
  EXPECT_LE(std::abs(m.final_h_err_m), 1.0);
  EXPECT_LE(m.max_climb_rate_mps, 8.0);
  EXPECT_EQ(m.saturated_steps, 0);
  ExpectEveryDesignCertified(o.loop);
}

TEST(PaperScenarios, Fig11SequentialStructureWithTable8ClimbWeightsStalls) {
  // Documented finding (docs/controller.md): the loop-wise certified designs of Eqs. 57–60 with
  // Table 8's climb weights do not climb on this model. If this starts passing, the docs
  // must change with it.
  const ScenarioFile f = LoadScenarioFile(kPaper / "fig11_climb.toml");
  const FlightResult o = Fly(Find(f, "sequential"));
  EXPECT_EQ(ToString(o.status), "stalled") << o.message;
}

TEST(PaperScenarios, Table9RunsAllThirteenStepsAndCostGrowsWithLargeSteps) {
  const ScenarioFile f = LoadScenarioFile(kPaper / "table9_nominal.toml");
  ASSERT_EQ(f.scenarios.size(), 13u);
  const int expected_steps[] = {1, 2, 3, 5, 8, 10, 15, 20, 30, 40, 50, 70, 100};
  double j3 = 0.0, j100 = 0.0;
  for (std::size_t i = 0; i < f.scenarios.size(); ++i) {
    EXPECT_EQ(f.scenarios[i].loop.steps, expected_steps[i]);
    const FlightResult o = Fly(f.scenarios[i]);
    ASSERT_EQ(ToString(o.status), "ok") << f.scenarios[i].name << ": " << o.message;
    EXPECT_EQ(o.loop.summary.n_redesigns, (1000 + expected_steps[i] - 1) / expected_steps[i]);
    if (expected_steps[i] == 3) j3 = o.loop.summary.cost_J;
    if (expected_steps[i] == 100) j100 = o.loop.summary.cost_J;
  }
  // The paper's Table 9 has J(100)/J(3) = 1.198; a coarser redesign must cost more.
  EXPECT_GT(j100 / j3, 1.05);
}

TEST(PaperScenarios, DiscreteControlUpdateLimitCyclesWithPaperWeights) {
  // docs/controller.md: controls held over 0.1 s and updated by dt·μ put the elevator into a
  // limit cycle (the servo poles near −15 ± 14j rad/s are too fast for the sample).
  ScenarioFile f = LoadScenarioFile(kPaper / "fig12_cruise.toml");
  FlightSpec s = Find(f, "full");
  s.loop.update = ControlUpdate::kDiscrete;
  s.loop.simulation.t_end_s = 30.0;
  const FlightResult o = Fly(s);
  EXPECT_GT(o.loop.summary.saturated_steps, 50);
}

// AN-NDI on the paper's flights (issue: "tracks fig11_climb and fig12_cruise at κ = 3").
TEST(PaperScenarios, AnNdiHoldsTheCruiseUnderSevereIce) {
  const ScenarioFile f = LoadScenarioFile(kPaper / "fig12_cruise.toml");
  const FlightSpec& s = Find(f, "an_ndi");
  ASSERT_EQ(ControllerName(s.controller), "an_ndi");
  const FlightResult o = Fly(s);
  ASSERT_EQ(ToString(o.status), "ok") << o.message;
  const ClosedLoopSummary& m = o.loop.summary;
  EXPECT_LE(m.max_abs_h_err_m, 2.0);
  EXPECT_LE(m.max_abs_u_err_mps, 0.3);
  EXPECT_TRUE(o.loop.frozen.empty());  // no frozen-time design
  EXPECT_EQ(o.an_ndi.size(), o.loop.samples.size());
  // summary.json names the controller.
  const fs::path dir = icestab::testing::TempDir("icestab_paper_an_ndi");
  fs::remove_all(dir);
  WriteScenarioOutputs(dir, s, o);
  std::ifstream in(dir / "an_ndi" / "summary.json");
  std::stringstream json;
  json << in.rdbuf();
  EXPECT_NE(json.str().find("\"controller\": \"an_ndi\""), std::string::npos);
  EXPECT_TRUE(fs::exists(dir / "an_ndi" / "an_ndi.csv"));
  EXPECT_FALSE(fs::exists(dir / "an_ndi" / "frozen.csv"));
}

TEST(PaperScenarios, AnNdiClimbsAndHoldsUnderSevereIce) {
  const ScenarioFile f = LoadScenarioFile(kPaper / "fig11_climb.toml");
  const FlightResult o = Fly(Find(f, "an_ndi"));
  ASSERT_EQ(ToString(o.status), "ok") << o.message;
  const ClosedLoopSummary& m = o.loop.summary;
  EXPECT_LE(m.max_climb_rate_mps, 8.0);
  // Without integral action in the altitude loop the growing ice leaves a lag of about 2 m at
  // 100 s (docs/validation.md); the aircraft is within 3 m of 1800 m from 80 s on.
  for (const ClosedLoopSample& c : o.loop.samples) {
    if (c.base.t >= 80.0) {
      ASSERT_LE(std::abs(c.base.h - 1800.0), 3.0) << "t = " << c.base.t;
    }
  }
  EXPECT_LE(m.max_abs_u_err_mps, 0.3);
  EXPECT_EQ(m.saturated_steps, 0);
}

// The coupled closed-loop spectrum (ClosedLoopOptions::coupled_spectrum, central differences
// of the whole closed-loop field). Full structure: a similarity of Ā − B̄K̄, so the recorded
// design eigenvalues are recovered (an independent check of them). Sequential: the loop-wise
// certificates do not certify the coupled loop — with the Table 8 climb weights every loop is
// certified while the coupled closed loop is unstable from t = 0 (the stall at 11.1 s).
std::vector<std::complex<double>> Sorted(const auto& v) {
  std::vector<std::complex<double>> out(v.data(), v.data() + v.size());
  std::sort(out.begin(), out.end(), [](auto a, auto b) {
    return a.real() != b.real() ? a.real() < b.real() : a.imag() < b.imag();
  });
  return out;
}

TEST(PaperScenarios, CoupledSpectrumOfTheFullStructureIsTheDesignSpectrum) {
  const ScenarioFile f = LoadScenarioFile(kPaper / "fig11_climb.toml");
  FlightSpec s = Find(f, "full");
  s.loop.coupled_spectrum = true;
  s.loop.simulation.t_end_s = 30.0;
  const FlightResult o = Fly(s);
  ASSERT_EQ(ToString(o.status), "ok") << o.message;
  double worst = 0.0;
  for (const FrozenRecord& r : o.loop.frozen) {
    const auto design = Sorted(r.design.eig_closed);
    const auto coupled = Sorted(r.coupled_eigenvalues);
    ASSERT_EQ(design.size(), coupled.size()) << "t = " << r.t;
    for (std::size_t i = 0; i < design.size(); ++i) {
      worst = std::max(worst, std::abs(design[i] - coupled[i]) / std::max(1.0, std::abs(design[i])));
    }
    EXPECT_LT(r.coupled_abscissa, 0.0);
  }
  EXPECT_LT(worst, 1e-5);  // central differences, step 1e-6: measured 2e-6
}

TEST(PaperScenarios, LoopCertificatesDoNotCertifyTheCoupledSequentialLoop) {
  const ScenarioFile f = LoadScenarioFile(kPaper / "fig11_climb.toml");
  FlightSpec paper = Find(f, "sequential");
  paper.loop.coupled_spectrum = true;
  const FlightResult o = Fly(paper);
  ASSERT_EQ(ToString(o.status), "stalled");
  ASSERT_FALSE(o.loop.frozen.empty());
  EXPECT_GT(o.loop.summary.min_certificate_margin, 0.0);  // every loop certified …
  EXPECT_GT(o.loop.frozen.front().coupled_abscissa, 0.3);  // … the coupled loop unstable at t = 0
  FlightSpec tuned = Find(f, "sequential_tuned");
  tuned.loop.coupled_spectrum = true;
  const FlightResult t = Fly(tuned);
  ASSERT_EQ(ToString(t.status), "ok") << t.message;
  for (const FrozenRecord& r : t.loop.frozen) ASSERT_LT(r.coupled_abscissa, 0.0) << r.t;
}

// Issue 15: the time-varying certificate is a proof, so a window it does not bound is a bug.
// Every ARS-LQR scenario of the paper's files (they switch analysis.ltv on): ‖Φ(t + W, t)‖₂ ≤
// c·e^{rW} for every window, and σ_max(Φ(T, 0)) ≤ c·e^{rT}.
TEST(PaperScenarios, TheTimeVaryingCertificateBoundsEveryWindowOfEveryScenario) {
  int flights = 0;
  for (const char* file : {"fig11_climb.toml", "fig12_cruise.toml", "table9_nominal.toml"}) {
    const ScenarioFile f = LoadScenarioFile(kPaper / file);
    for (const FlightSpec& spec : f.scenarios) {
      if (!std::holds_alternative<ArsLqrSpec>(spec.controller)) continue;
      ASSERT_TRUE(spec.loop.ltv) << file << " " << spec.name;
      const FlightResult o = Fly(spec);
      const LtvSummary& s = o.loop.summary.ltv;
      if (o.loop.summary.t_end_s <= 0.0) continue;
      ASSERT_TRUE(s.computed) << file << " " << spec.name;
      ++flights;
      const double log_c = std::log(s.bound_constant);
      const double W = spec.loop.ltv_options.window_s;
      for (const LtvWindow& w : o.loop.ltv_windows) {
        EXPECT_LE(w.log_growth, log_c + s.rate_bound * W + 1e-9)
            << file << " " << spec.name << " window at " << w.t_s;
      }
      EXPECT_LE(s.growth_exponent * s.t_end_s, log_c + s.rate_bound * s.t_end_s + 1e-9)
          << file << " " << spec.name;
      EXPECT_EQ(s.certified, s.rate_bound < 0.0);
    }
  }
  EXPECT_GE(flights, 5);
}

}  // namespace
}  // namespace icestab
