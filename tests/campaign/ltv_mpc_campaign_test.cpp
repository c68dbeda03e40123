// SPDX-License-Identifier: GPL-3.0-or-later
// ltv_mpc in campaigns: every step of every run of a test campaign within every range and rate
// limit (read back from the recorded time series), the QP record in runs.csv, and each new key
// refused with file:line, key, value and what is allowed.
#include <cmath>
#include <filesystem>
#include <cstdio>
#include <fstream>
#include <iterator>
#include <string>

#include <gtest/gtest.h>

#include "icestab/campaign/campaign.hpp"
#include "icestab/campaign/engine.hpp"
#include "icestab/common/csv.hpp"
#include "icestab/common/input_error.hpp"
#include "support/temp_dir.hpp"

namespace icestab {
namespace {

namespace fs = std::filesystem;
const fs::path kSource(ICESTAB_SOURCE_DIR);
constexpr double kDeg = 3.14159265358979323846 / 180.0;

fs::path Write(const std::string& name, const std::string& text) {
  const fs::path p = icestab::testing::TempDir() / name;
  std::ofstream(p) << text;
  return p;
}

std::string MpcCampaignText(const std::string& controller_keys) {
  return "name = \"mpc_limits\"\naircraft = \"" +
         (kSource / "campaigns/aircraft/twin_otter_elevator5.toml").string() +
         "\"\nseed = 3\n[reference]\nh_ref = 1800.0\n[simulation]\nt_end = 30.0\n"
         "[icing]\nkappa = [1.0, 3.0, 4.0]\nallow_extrapolation = true\n"
         "[controller]\ntype = \"ltv_mpc\"\nweights = \"paper_cruise\"\n" +
         controller_keys +
         "[initial_conditions]\ncount = 3\n"
         "h = { distribution = \"uniform\", min = -20.0, max = 20.0 }\n"
         "alpha_deg = { distribution = \"uniform\", min = -1.0, max = 1.0 }\n"
         "[record]\nframe = 0\n";
}

// Writes the campaign `text` as NAME.toml, runs it on two threads into a fresh NAME_out and
// returns that folder.
fs::path RunInto(const std::string& text, const std::string& name) {
  const icestab::Campaign c = LoadCampaign(Write(name + ".toml", text));
  const fs::path out = icestab::testing::TempDir() / (name + "_out");
  fs::remove_all(out);
  EngineOptions o;
  o.out = out;
  o.threads = 2;
  RunCampaign(c, o);
  return out;
}

TEST(LtvMpcCampaign, EveryStepOfEveryRunIsWithinEveryLimit) {
  std::string text = MpcCampaignText(
      "elevator_rate_limit_deg_s = 2.0\nthrottle_rate_limit_per_s = 0.02\nhorizon_steps = 20\n");
  text.replace(text.find("frame = 0"), 9, "frozen = \"none\"\ntimeseries = \"all\"");
  const fs::path out = RunInto(text, "mpc_limits");
  const CsvTable runs = CsvTable::Read(out / "runs.csv");
  ASSERT_EQ(runs.records().size(), 9u);
  const double lo[2] = {-5.0 * kDeg, 0.0}, hi[2] = {5.0 * kDeg, 1.0};
  const double rate[2] = {2.0 * kDeg, 0.02};
  double worst[2] = {0.0, 0.0};
  int active_steps = 0;
  for (std::size_t r = 0; r < runs.records().size(); ++r) {
    const auto& row = runs.records()[r];
    EXPECT_EQ(row[runs.Column("controller")], "ltv_mpc");
    EXPECT_EQ(row[runs.Column("status")], "ok") << row[runs.Column("message")];
    EXPECT_EQ(CsvNumber(runs, r, runs.Column("mpc_qp_failures")), 0.0);
    EXPECT_EQ(CsvNumber(runs, r, runs.Column("mpc_qp_solves")), 300.0);
    char name[64];
    std::snprintf(name, sizeof name, "timeseries/run_%08d.csv",
                  static_cast<int>(CsvNumber(runs, r, runs.Column("run_id"))));
    const CsvTable ts = CsvTable::Read(out / name);
    const std::size_t t_col = ts.Column("t"), cols[2] = {ts.Column("delta_e_cmd"),
                                                         ts.Column("delta_t_cmd")};
    ASSERT_EQ(ts.records().size(), 301u);
    for (std::size_t k = 0; k < ts.records().size(); ++k) {
      for (int j = 0; j < 2; ++j) {
        const double v = CsvNumber(ts, k, cols[j]);
        EXPECT_GE(v, lo[j] - 1e-12) << name << " step " << k;
        EXPECT_LE(v, hi[j] + 1e-12) << name << " step " << k;
        if (k == 0) continue;
        const double dt = CsvNumber(ts, k, t_col) - CsvNumber(ts, k - 1, t_col);
        const double r_j = std::abs(v - CsvNumber(ts, k - 1, cols[j])) / dt;
        EXPECT_LE(r_j, rate[j] * (1.0 + 1e-9) + 1e-12) << name << " step " << k << " ch " << j;
        worst[j] = std::max(worst[j], r_j / rate[j]);
        if (r_j > rate[j] * (1.0 - 1e-6)) ++active_steps;
      }
    }
  }
  std::printf("[ measured ] largest |rate|/limit: elevator %.9f, throttle %.9f; %d steps at a "
              "rate limit\n",
              worst[0], worst[1], active_steps);
  EXPECT_GT(active_steps, 0);  // the limits are meant to bind
}

// The QP's form (`qp_form`) changes how each plan is computed, not the plan: the condensed
// and the augmented QPs give the same flights to the QP's tolerance, and the manifest says
// which form flew.
TEST(LtvMpcCampaign, QpFormsFlyTheSameFlights) {
  std::vector<double> costs[2];
  const char* forms[2] = {"condensed", "augmented"};
  for (int f = 0; f < 2; ++f) {
    std::string text = MpcCampaignText("elevator_rate_limit_deg_s = 2.0\nqp_form = \"" +
                                       std::string(forms[f]) + "\"\n");
    text.replace(text.find("count = 3"), 9, "count = 1");
    text.replace(text.find("frame = 0"), 9, "frozen = \"none\"");
    const fs::path out = RunInto(text, "mpc_forms");
    const CsvTable runs = CsvTable::Read(out / "runs.csv");
    ASSERT_EQ(runs.records().size(), 3u);
    for (std::size_t r = 0; r < runs.records().size(); ++r) {
      EXPECT_EQ(runs.records()[r][runs.Column("status")], "ok");
      EXPECT_EQ(CsvNumber(runs, r, runs.Column("mpc_qp_failures")), 0.0);
      costs[f].push_back(CsvNumber(runs, r, runs.Column("cost_J")));
    }
    std::ifstream manifest(out / "manifest.json");
    const std::string m((std::istreambuf_iterator<char>(manifest)), std::istreambuf_iterator<char>());
    EXPECT_NE(m.find("\"qp_form\": \"" + std::string(forms[f]) + "\""), std::string::npos);
  }
  for (std::size_t r = 0; r < costs[0].size(); ++r) {
    EXPECT_NEAR(costs[0][r], costs[1][r], 1e-6 * costs[1][r]) << "run " << r;
    std::printf("[ measured ] run %zu: J condensed %.12g, augmented %.12g\n", r, costs[0][r],
                costs[1][r]);
  }
}

TEST(LtvMpcCampaign, BadKeysNameFileLineKeyValueAndWhatIsAllowed) {
  struct Case {
    const char* keys;
    const char* key;
    const char* allowed;
  };
  for (const Case& k : {Case{"horizon_steps = 0\n", "horizon_steps", "1"},
                        Case{"sample_s = 0.15\n", "sample_s", "multiple"},
                        Case{"elevator_rate_limit_deg_s = -1.0\n", "elevator_rate_limit_deg_s", "> 0"},
                        Case{"throttle_rate_limit_per_s = 0.0\n", "throttle_rate_limit_per_s", "> 0"},
                        Case{"elevator_min_deg = 3.0\nelevator_max_deg = 1.0\n", "elevator_max_deg",
                             "elevator_min_deg < elevator_max_deg"},
                        Case{"throttle_max = 1.5\n", "throttle_max", "1"},
                        Case{"structure = \"sequential\"\n", "structure", "full"},
                        Case{"control_update = \"discrete\"\n", "control_update", "sample_s"},
                        Case{"qp_form = \"dense\"\n", "qp_form", "condensed"}}) {
    std::string text = MpcCampaignText(k.keys);
    text.replace(text.find("frame = 0"), 9, "frozen = \"none\"");
    const fs::path file = Write("mpc_bad.toml", text);
    try {
      LoadCampaign(file);
      ADD_FAILURE() << k.keys << " was accepted";
    } catch (const InputError& e) {
      ASSERT_FALSE(e.problems().empty()) << k.keys;
      const InputProblem& p = e.problems().front();
      EXPECT_EQ(p.file.find("mpc_bad.toml") != std::string::npos, true) << e.what();
      EXPECT_GT(p.line, 0) << e.what();
      EXPECT_NE(p.key.find(k.key), std::string::npos) << e.what();
      EXPECT_FALSE(p.given.empty()) << e.what();
      EXPECT_NE(p.allowed.find(k.allowed), std::string::npos) << e.what();
    }
  }
}

}  // namespace
}  // namespace icestab
