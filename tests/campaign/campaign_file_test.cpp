// SPDX-License-Identifier: GPL-3.0-or-later
// Malformed campaign files: each must be rejected before any run with a message naming the
// file, the line, the key and what is allowed.
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "support/temp_dir.hpp"

#include "icestab/campaign/campaign.hpp"
#include "icestab/common/input_error.hpp"

namespace icestab {
namespace {

namespace fs = std::filesystem;
const fs::path kSource(ICESTAB_SOURCE_DIR);

std::string Base() {
  return "name = \"t\"\n"                                                               // 1
         "aircraft = \"" + (kSource / "campaigns/aircraft/twin_otter.toml").string() + "\"\n"  // 2
         "seed = 3\n"                                                                   // 3
         "[simulation]\n"                                                               // 4
         "t_end = 10.0\n"                                                               // 5
         "[icing]\n"                                                                    // 6
         "kappa = [1.0, 3.0]\n"                                                         // 7
         "[controller]\n"                                                               // 8
         "type = \"ars_lqr\"\n"                                                         // 9
         "steps = [3, 10]\n"                                                            // 10
         "[initial_conditions]\n"                                                       // 11
         "count = 4\n"                                                                  // 12
         "h = { distribution = \"uniform\", min = -5.0, max = 5.0 }\n"                  // 13
         "[record]\n"                                                                   // 14
         "frozen = \"all\"\n";                                                          // 15
}

struct BadCase {
  const char* name;
  std::string from;     ///< text of Base() to replace (empty: append `to`)
  std::string to;
  const char* key;      ///< the key the message must name
  int line;             ///< the line it must name
  const char* allowed;  ///< a piece of the "allowed" text
};

std::vector<BadCase> Cases() {
  return {
      // Issue 15: the time-varying analysis' windows (appended: lines 16-17).
      {"ltv_window_zero", "frozen = \"all\"\n", "frozen = \"all\"\n[analysis]\nltv_window_s = 0\n",
       "analysis.ltv_window_s", 17, "> 0"},
      {"ltv_stride_negative", "frozen = \"all\"\n",
       "frozen = \"all\"\n[analysis]\nltv_window_stride_s = -1\n", "analysis.ltv_window_stride_s",
       17, "> 0"},
      {"ltv_not_bool", "frozen = \"all\"\n", "frozen = \"all\"\n[analysis]\nltv = \"yes\"\n",
       "analysis.ltv", 17, "true"},
      // Issue 16 item 3: the optimal-cost bound.
      {"optimal_bound_not_bool", "frozen = \"all\"\n",
       "frozen = \"all\"\n[analysis]\noptimal_bound = 1\n", "analysis.optimal_bound", 17, "true"},
      {"optimal_bound_misspelt", "frozen = \"all\"\n",
       "frozen = \"all\"\n[analysis]\noptimal_bnd = true\n", "analysis.optimal_bnd", 17,
       "did you mean \"optimal_bound\""},
      // Issue 18: the name chooses the default store results/<name>: one folder name.
      {"name_absolute", "name = \"t\"\n", "name = \"/tmp/icestab_escape\"\n", "name", 1,
       "one folder name"},
      {"name_parent", "name = \"t\"\n", "name = \"../../x\"\n", "name", 1, "one folder name"},
      {"unknown_top_key", "seed = 3\n", "seed = 3\nsed = 4\n", "sed", 4, "did you mean \"seed\""},
      {"unknown_table", "[record]\n", "[recrd]\nx = 1\n[record]\n", "recrd", 14, "keys here are"},
      {"unknown_icing_key", "kappa = [1.0, 3.0]\n", "kappa = [1.0, 3.0]\nkapa = 2\n",
       "icing.kapa", 8, "did you mean \"kappa\""},
      {"seed_string", "seed = 3\n", "seed = \"three\"\n", "seed", 3, "an integer in [0,"},
      {"seed_negative", "seed = 3\n", "seed = -3\n", "seed", 3, "an integer in [0,"},
      {"kappa_above_3", "kappa = [1.0, 3.0]", "kappa = [1.0, 3.5]", "icing.kappa", 7,
       "allow_extrapolation = true"},
      {"kappa_below_1", "kappa = [1.0, 3.0]", "kappa = 0.5", "icing.kappa", 7, "[1, 3]"},
      {"kappa_negative_extrapolated", "kappa = [1.0, 3.0]",
       "kappa = -1.0\nallow_extrapolation = true", "icing.kappa", 7, "kappa >= 0"},
      {"kappa_empty", "kappa = [1.0, 3.0]", "kappa = []", "icing.kappa", 7, "a list of numbers"},
      {"kappa_string", "kappa = [1.0, 3.0]", "kappa = \"severe\"", "icing.kappa", 7,
       "{from, to, count}"},
      {"kappa_list_string", "kappa = [1.0, 3.0]", "kappa = [1.0, \"x\"]", "icing.kappa", 7,
       "a list of numbers"},
      {"kappa_range_no_count", "kappa = [1.0, 3.0]", "kappa = { from = 1.0, to = 3.0 }",
       "icing.kappa.count", 7, "an integer in [1,"},
      {"kappa_range_above", "kappa = [1.0, 3.0]", "kappa = { from = 1.0, to = 4.0, count = 3 }",
       "icing.kappa", 7, "allow_extrapolation"},
      {"kappa_distribution_unknown", "kappa = [1.0, 3.0]",
       "kappa = { distribution = \"beta\", min = 1.0, max = 2.0, count = 3 }",
       "icing.kappa.distribution", 7, "\"uniform\""},
      {"steps_empty", "steps = [3, 10]", "steps = []", "controller.steps", 10, "non-empty list"},
      {"steps_zero", "steps = [3, 10]", "steps = [0, 3]", "controller.steps", 10, "integer >= 1"},
      {"steps_float", "steps = [3, 10]", "steps = 2.5", "controller.steps", 10, "integer >= 1"},
      {"controller_type", "type = \"ars_lqr\"", "type = \"pid\"", "controller.type", 9,
       "\"ars_lqr\""},
      {"structure", "steps = [3, 10]\n", "steps = [3, 10]\nstructure = \"cascade\"\n",
       "controller.structure", 11, "\"sequential\""},
      {"lambda_mode", "steps = [3, 10]\n", "steps = [3, 10]\nlambda.mode = \"max\"\n",
       "controller.lambda.mode", 11, "\"mode_shift\""},
      {"lambda_gain_negative", "steps = [3, 10]\n", "steps = [3, 10]\nlambda.gain = -1.1\n",
       "controller.lambda.gain", 11, ">= 0"},
      {"q_wrong_length", "steps = [3, 10]\n", "steps = [3, 10]\nq = [1.0, 2.0]\n",
       "controller.q", 11, "at least 7 numbers"},
      {"r_zero", "steps = [3, 10]\n", "steps = [3, 10]\nr = [0.0, 1.0]\n", "controller.r", 11,
       "> 0"},
      {"ic_count_zero", "count = 4", "count = 0", "initial_conditions.count", 12,
       "an integer in [1,"},
      {"ic_distribution", "distribution = \"uniform\"", "distribution = \"gauss\"",
       "initial_conditions.h.distribution", 13, "\"truncated_normal\""},
      {"ic_min_above_max", "min = -5.0, max = 5.0", "min = 5.0, max = -5.0",
       "initial_conditions.h.max", 13, "max >= min"},
      {"ic_normal_no_sigma", "h = { distribution = \"uniform\", min = -5.0, max = 5.0 }",
       "h = { distribution = \"normal\" }", "initial_conditions.h.sigma", 13, "> 0"},
      {"ic_unknown_dimension", "count = 4\n", "count = 4\nvelocity = { distribution = \"fixed\", value = 1.0 }\n",
       "initial_conditions.velocity", 13, "\"theta_deg\", \"u\" or \"w\""},
      {"ic_missing_file", "count = 4\n", "file = \"nowhere.csv\"\n", "initial_conditions.file", 12,
       "dh,du,dalpha_deg"},
      {"ic_w_and_alpha", "count = 4\n",
       "count = 4\nw = { distribution = \"fixed\", value = 0.1 }\n"
       "alpha_deg = { distribution = \"fixed\", value = 0.1 }\n",
       "initial_conditions.alpha_deg", 14, "either w"},
      {"record_frozen", "frozen = \"all\"", "frozen = \"some\"", "record.frozen", 15,
       "\"abscissa\""},
      {"record_count_without_first", "frozen = \"all\"",
       "frozen = \"all\"\ntimeseries_count = 3", "record.timeseries_count", 16,
       "timeseries = \"first\""},
      {"dt_zero", "t_end = 10.0", "t_end = 10.0\ndt = 0.0", "simulation.dt", 6, "(s)"},
      {"t_end_string", "t_end = 10.0", "t_end = \"long\"", "simulation.t_end", 5, "(s)"},
      {"missing_aircraft", "aircraft = \"", "aircraft = \"missing/", "aircraft", 2,
       "a path to an aircraft TOML file"},
      {"name_wrong_type", "name = \"t\"", "name = 5", "name", 1, "a string"},
      {"ic_list_short_row", "count = 4\n", "list = [[1.0, 2.0]]\n",
       "initial_conditions.list", 12, "lists of 5 numbers"},
      {"ic_list_and_count", "count = 4\n", "count = 4\nlist = [[0, 0, 0, 0, 0]]\n",
       "initial_conditions.count", 12, "either list"},
      {"an_ndi_k_a_length", "type = \"ars_lqr\"\nsteps = [3, 10]\n",
       "type = \"an_ndi\"\nan_ndi.k_a = [1.0, 2.0]\n", "controller.an_ndi.k_a", 10,
       "a list of at least 3 numbers"},
      {"an_ndi_preset", "type = \"ars_lqr\"\nsteps = [3, 10]\n",
       "type = \"an_ndi\"\nan_ndi.preset = \"fast\"\n", "controller.an_ndi.preset", 10,
       "\"paper_cruise\""},
      {"an_ndi_unknown_key", "type = \"ars_lqr\"\nsteps = [3, 10]\n",
       "type = \"an_ndi\"\nan_ndi.gama = 60\n", "controller.an_ndi.gama", 10,
       "did you mean \"gamma\""},
      {"an_ndi_width_zero", "type = \"ars_lqr\"\nsteps = [3, 10]\n",
       "type = \"an_ndi\"\nan_ndi.widths = [100, 10, 1, 0]\n", "controller.an_ndi.widths", 10,
       "> 0"},
      {"an_ndi_altitude_law", "type = \"ars_lqr\"\nsteps = [3, 10]\n",
       "type = \"an_ndi\"\nan_ndi.altitude_law = \"integral\"\n",
       "controller.an_ndi.altitude_law", 10, "\"climb_rate\""},
      {"reference_out_of_range", "[record]\n", "[reference]\nh_ref = -50.0\n[record]\n",
       "reference.h_ref", 15, "[0, 11000]"},
      // The plant and the design model (docs/plant.md).
      {"design_ice_unknown", "steps = [3, 10]\n",
       "steps = [3, 10]\ndesign_model.ice = \"psychic\"\n", "controller.design_model.ice", 11,
       "\"estimated\""},
      {"design_delay_needs_estimated", "steps = [3, 10]\n",
       "steps = [3, 10]\ndesign_model.delay_s = 5.0\n", "controller.design_model.delay_s", 11,
       "ice = \"estimated\""},
      {"design_kappa_factor_negative", "steps = [3, 10]\n",
       "steps = [3, 10]\ndesign_model.ice = \"estimated\"\ndesign_model.kappa_factor = -1\n",
       "controller.design_model.kappa_factor", 12, "> 0"},
      {"design_aero_unknown", "steps = [3, 10]\n",
       "steps = [3, 10]\ndesign_model.aero = \"cfd\"\n", "controller.design_model.aero", 11,
       "\"plant\""},
      {"design_actuators_without_plant_actuators", "steps = [3, 10]\n",
       "steps = [3, 10]\ndesign_model.actuators = true\n", "controller.design_model", 11,
       "[plant.actuators]"},
      {"design_actuator_weight_needs_actuators", "steps = [3, 10]\n",
       "steps = [3, 10]\ndesign_model.actuator_rate_weight = 1.0\n",
       "controller.design_model.actuator_rate_weight", 11, "actuators = true"},
      {"design_label_duplicate", "steps = [3, 10]\n",
       "steps = [3, 10]\n[[controller.design_model]]\nlabel = \"a\"\n"
       "[[controller.design_model]]\nlabel = \"a\"\n",
       "controller.design_model[1].label", 14, "unique"},
      {"dispersion_sigma_too_large", "[record]\n",
       "[plant.dispersions]\naero = { distribution = \"normal\", sigma = 0.5 }\n[record]\n",
       "plant.dispersions.aero.sigma", 15, "sigma < 1/3"},
      {"dispersion_distribution", "[record]\n",
       "[plant.dispersions]\nmass = { distribution = \"lognormal\", sigma = 0.1 }\n[record]\n",
       "plant.dispersions.mass.distribution", 15, "\"uniform\""},
      {"dispersion_unknown_group", "[record]\n",
       "[plant.dispersions]\nmas = { distribution = \"normal\", sigma = 0.1 }\n[record]\n",
       "plant.dispersions.mas", 15, "did you mean \"mass\""},
      {"actuator_rate_without_lag", "[record]\n",
       "[plant.actuators]\nelevator_rate_deg_s = 40.0\n[record]\n",
       "plant.actuators.elevator_rate_deg_s", 15, "elevator_tau_s > 0"},
      {"actuator_tau_negative", "[record]\n", "[plant.actuators]\nthrottle_tau_s = -1.0\n[record]\n",
       "plant.actuators.throttle_tau_s", 15, ">= 0"},
      {"sensor_sigma_negative", "[record]\n", "[plant.sensors.noise]\nh_m = -0.5\n[record]\n",
       "plant.sensors.noise.h_m", 15, ">= 0"},
      {"sensor_unknown_key", "[record]\n", "[plant.sensors.noise]\nh = 0.5\n[record]\n",
       "plant.sensors.noise.h", 15, "did you mean \"h_m\""},
      {"turbulence_intensity", "[record]\n",
       "[plant.turbulence]\nintensity = \"hurricane\"\n[record]\n", "plant.turbulence.intensity",
       15, "\"moderate\""},
      {"turbulence_sigma_needs_sigma", "[record]\n",
       "[plant.turbulence]\nintensity = \"light\"\nsigma_mps = 2.0\n[record]\n",
       "plant.turbulence.sigma_mps", 16, "intensity = \"sigma\""},
  };
}

TEST(CampaignFile, ControllerStringIsShorthandForItsType) {
  const fs::path dir = icestab::testing::TempDir("icestab_campaign_file_test");
  fs::create_directories(dir);
  // In a [[scenario]], beside the file's [controller] table.
  std::string text = Base() + "[[scenario]]\nname = \"lqr\"\n[[scenario]]\nname = \"ndi\"\n"
                              "controller = \"an_ndi\"\n";
  std::ofstream(dir / "shorthand.toml") << text;
  const Campaign c = LoadCampaign(dir / "shorthand.toml");
  ASSERT_EQ(c.variants.size(), 2u);
  EXPECT_EQ(ControllerName(c.variants[0].scenario.controller), "ars_lqr");
  EXPECT_EQ(c.variants[0].steps, (std::vector<int>{3, 10}));
  EXPECT_EQ(ControllerName(c.variants[1].scenario.controller), "an_ndi");
  EXPECT_EQ(c.variants[1].steps, (std::vector<int>{1}));
  // At the top level of a file without a [controller] table.
  text = Base();
  text.replace(text.find("[controller]\ntype = \"ars_lqr\"\nsteps = [3, 10]\n"),
               std::string("[controller]\ntype = \"ars_lqr\"\nsteps = [3, 10]\n").size(), "");
  text = "controller = \"an_ndi\"\n" + text;
  std::ofstream(dir / "shorthand_top.toml") << text;
  EXPECT_EQ(ControllerName(LoadCampaign(dir / "shorthand_top.toml").variants[0].scenario.controller),
            "an_ndi");
  // A bad value names the key and the allowed values.
  std::ofstream(dir / "shorthand_bad.toml") << Base() + "[[scenario]]\nname = \"x\"\ncontroller = \"pid\"\n";
  try {
    LoadCampaign(dir / "shorthand_bad.toml");
    ADD_FAILURE() << "accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("controller"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("\"an_ndi\""), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(":18:"), std::string::npos) << e.what();
  }
}

TEST(CampaignFile, BaseFileIsValid) {
  const fs::path p = icestab::testing::TempDir("icestab_campaign_file_test") / "base.toml";
  fs::create_directories(p.parent_path());
  std::ofstream(p) << Base();
  const Campaign c = LoadCampaign(p);
  EXPECT_EQ(c.run_count, 2 * 2 * 4);
}

TEST(CampaignFile, EveryMalformedFileNamesFileLineKeyAndWhatIsAllowed) {
  const std::vector<BadCase> cases = Cases();
  ASSERT_GE(cases.size(), 30u);
  for (const BadCase& bc : cases) {
    std::string text = Base();
    const std::size_t pos = text.find(bc.from);
    ASSERT_NE(pos, std::string::npos) << bc.name;
    text.replace(pos, bc.from.size(), bc.to);
    const fs::path p =
        icestab::testing::TempDir("icestab_campaign_file_test") / (std::string(bc.name) + ".toml");
    std::ofstream(p) << text;
    try {
      LoadCampaign(p);
      ADD_FAILURE() << bc.name << ": accepted";
    } catch (const InputError& e) {
      bool found = false;
      for (const InputProblem& q : e.problems()) {
        if (q.key != bc.key) continue;
        found = true;
        EXPECT_EQ(q.file, p.string()) << bc.name;
        EXPECT_EQ(q.line, bc.line) << bc.name << "\n" << e.what();
        EXPECT_NE(q.allowed.find(bc.allowed), std::string::npos) << bc.name << "\n" << e.what();
        EXPECT_NE(std::string(e.what()).find(p.string() + ":" + std::to_string(bc.line) + ":"),
                  std::string::npos)
            << bc.name;
      }
      EXPECT_TRUE(found) << bc.name << ": no problem for key " << bc.key << "\n" << e.what();
    }
  }
}

// Issue 18: the run count is checked without overflow against a documented maximum
// (kMaxRunCount, docs/campaign-format.md "Run count"); 10¹³ runs loaded and then ended in
// std::bad_alloc, 2⁶⁴ read as 0 runs.
Campaign LoadWithCounts(const std::string& name, int kappas, int ics) {
  std::string text = Base();
  text.replace(text.find("kappa = [1.0, 3.0]"), 18,
               "kappa = { from = 1.0, to = 3.0, count = " + std::to_string(kappas) + " }");
  text.replace(text.find("steps = [3, 10]"), 15, "steps = 3");
  text.replace(text.find("count = 4"), 9, "count = " + std::to_string(ics));
  const fs::path p = icestab::testing::TempDir("icestab_campaign_file_test") / (name + ".toml");
  std::ofstream(p) << text;
  return LoadCampaign(p);
}

TEST(CampaignFile, RunCountAboveTheMaximumIsBadInputNamingTheCount) {
  try {
    LoadWithCounts("too_many_runs", 1000000, 10000000);
    ADD_FAILURE() << "10^13 runs accepted";
  } catch (const InputError& e) {
    ASSERT_EQ(e.problems().size(), 1u) << e.what();
    const InputProblem& q = e.problems()[0];
    EXPECT_EQ(q.key, "initial_conditions.count") << e.what();
    EXPECT_EQ(q.line, 12) << e.what();
    EXPECT_EQ(q.given, "10000000");
    EXPECT_NE(q.problem.find("10000000000000 runs"), std::string::npos) << q.problem;
    EXPECT_NE(q.problem.find("1000000 kappa x 1 N x 10000000 initial conditions"),
              std::string::npos) << q.problem;
    EXPECT_NE(q.allowed.find("at most 1000000000 runs"), std::string::npos) << q.allowed;
  }
  EXPECT_THROW(LoadWithCounts("one_too_many", 101, 10000000), InputError);
}

TEST(CampaignFile, TheMaximumRunCountLoadsAndEveryRunIdMapsToItsKappaAndInitialCondition) {
  const Campaign c = LoadWithCounts("most_runs", 100, 10000000);
  ASSERT_EQ(c.run_count, kMaxRunCount);
  ASSERT_EQ(kMaxRunCount, 1000000000);
  // Run ids count κ slowest, then N (one here), then the initial condition.
  for (const std::int64_t id : {std::int64_t{0}, std::int64_t{9999999}, std::int64_t{10000000},
                                std::int64_t{500000000}, std::int64_t{543210987},
                                kMaxRunCount - 1}) {
    const RunSpec r = DescribeRun(c, id);
    EXPECT_EQ(r.kappa_index, static_cast<int>(id / 10000000)) << id;
    EXPECT_EQ(r.ic_index, static_cast<int>(id % 10000000)) << id;
    EXPECT_DOUBLE_EQ(r.kappa, 1.0 + 2.0 * static_cast<double>(id / 10000000) / 99.0) << id;
  }
}

TEST(Campaign, RunsOfVariantRefusesAProductBeyondInt64InsteadOfWrapping) {
  Campaign c;
  c.variants.resize(1);
  c.variants[0].kappas.assign(std::size_t{1} << 20, 1.0);
  c.variants[0].steps.assign(std::size_t{1} << 21, 3);
  c.initial_conditions.count = 1 << 23;  // 2^20 · 2^21 · 2^23 = 2^64 runs, 0 when wrapped
  EXPECT_THROW(c.RunsOfVariant(0), std::overflow_error);
  c.initial_conditions.count = 1 << 21;  // 2^62: representable
  EXPECT_EQ(c.RunsOfVariant(0), std::int64_t{1} << 62);
}

TEST(CampaignFile, ProblemsAreReportedAllAtOnce) {
  std::string text = Base();
  text.replace(text.find("seed = 3"), 8, "seed = \"x\"");
  text.replace(text.find("count = 4"), 9, "count = 0");
  text.replace(text.find("frozen = \"all\""), 14, "frozen = 1");
  const fs::path p = icestab::testing::TempDir("icestab_campaign_file_test") / "many.toml";
  std::ofstream(p) << text;
  try {
    LoadCampaign(p);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_EQ(e.problems().size(), 3u) << e.what();
  }
}

TEST(CampaignFile, KappaRangeAndDistributionExpand) {
  const fs::path p = icestab::testing::TempDir("icestab_campaign_file_test") / "kappas.toml";
  std::string text = Base();
  text.replace(text.find("kappa = [1.0, 3.0]"), 18, "kappa = { from = 1.0, to = 3.0, count = 9 }");
  std::ofstream(p) << text;
  const Campaign c = LoadCampaign(p);
  ASSERT_EQ(c.variants[0].kappas.size(), 9u);
  EXPECT_EQ(c.variants[0].kappas[0], 1.0);
  EXPECT_DOUBLE_EQ(c.variants[0].kappas[4], 2.0);
  EXPECT_EQ(c.variants[0].kappas[8], 3.0);
  text = Base();
  text.replace(text.find("kappa = [1.0, 3.0]"), 18,
               "kappa = { distribution = \"uniform\", min = 1.5, max = 2.5, count = 50 }");
  std::ofstream(p) << text;
  const Campaign d = LoadCampaign(p);
  ASSERT_EQ(d.variants[0].kappas.size(), 50u);
  for (double k : d.variants[0].kappas) {
    EXPECT_GE(k, 1.5);
    EXPECT_LT(k, 2.5);
  }
  EXPECT_EQ(LoadCampaign(p).variants[0].kappas, d.variants[0].kappas);  // seeded: reproducible
}

TEST(CampaignFile, ExplicitInitialConditionsFromCsv) {
  const fs::path dir = icestab::testing::TempDir("icestab_campaign_file_test");
  std::ofstream(dir / "ics.csv") << "dh,du,dalpha_deg,dq_deg_s,dtheta_deg\n1,0,0.5,0,0\n-2,0.5,0,1,0\n";
  std::string text = Base();
  text.replace(text.find("count = 4\n"), 10, "file = \"" + (dir / "ics.csv").string() + "\"\n");
  text.replace(text.find("h = { distribution = \"uniform\", min = -5.0, max = 5.0 }\n"), 56, "");
  std::ofstream(dir / "csv.toml") << text;
  const Campaign c = LoadCampaign(dir / "csv.toml");
  EXPECT_EQ(c.initial_conditions.count, 2);
  EXPECT_EQ(DescribeRun(c, 1).delta[0], -2.0);
  EXPECT_NEAR(DescribeRun(c, 0).delta[2], 0.5 * 3.14159265358979 / 180.0, 1e-12);
}

TEST(CampaignFile, ExplicitInitialConditionsAsAList) {
  std::string text = Base();
  text.replace(text.find("count = 4\n"), 10, "list = [[1.0, 0.0, 0.5, 0.0, 0.0], [-2, 0.5, 0, 1, 0]]\n");
  text.replace(text.find("h = { distribution = \"uniform\", min = -5.0, max = 5.0 }\n"), 56, "");
  const fs::path p = icestab::testing::TempDir("icestab_campaign_file_test") / "list.toml";
  std::ofstream(p) << text;
  const Campaign c = LoadCampaign(p);
  EXPECT_EQ(c.initial_conditions.count, 2);
  EXPECT_EQ(c.run_count, 2 * 2 * 2);
  EXPECT_EQ(DescribeRun(c, 1).delta[1], 0.5);
  EXPECT_NEAR(DescribeRun(c, 1).delta[3], 3.14159265358979 / 180.0, 1e-12);
}

TEST(CampaignFile, PerturbationDistributionsRespectTheirBounds) {
  std::string text = Base();
  text.replace(text.find("count = 4"), 9, "count = 2000");
  text.replace(text.find("h = { distribution = \"uniform\", min = -5.0, max = 5.0 }"), 55,
               "h = { distribution = \"truncated_normal\", sigma = 3.0, min = -2.0, max = 1.0 }\n"
               "u = { distribution = \"normal\", mean = 1.0, sigma = 0.5 }");
  const fs::path p = icestab::testing::TempDir("icestab_campaign_file_test") / "dist.toml";
  std::ofstream(p) << text;
  const Campaign c = LoadCampaign(p);
  double mean_u = 0.0, var_u = 0.0;
  for (int i = 0; i < 2000; ++i) {
    const IcDelta d = DrawInitialCondition(c, i);
    EXPECT_GE(d[0], -2.0);
    EXPECT_LE(d[0], 1.0);
    mean_u += d[1] / 2000;
    var_u += (d[1] - 1.0) * (d[1] - 1.0) / 2000;
  }
  // Sample mean within 4 standard errors (0.5/√2000 = 0.011); variance within 10%.
  EXPECT_NEAR(mean_u, 1.0, 0.045);
  EXPECT_NEAR(var_u, 0.25, 0.025);
}

}  // namespace
}  // namespace icestab

namespace icestab {
namespace {

TEST(CampaignFile, TheWorkedExamplesOfTheDocsLoad) {
  // docs/campaign-format.md, "Worked examples, section by section": the full example and the
  // same with the two [[scenario]] variants must be valid campaigns.
  std::ifstream in(kSource / "docs/campaign-format.md");
  const std::string doc((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const std::size_t section = doc.find("## Worked examples, section by section");
  ASSERT_NE(section, std::string::npos);
  std::vector<std::string> blocks;
  for (std::size_t p = doc.find("```toml\n", section); p != std::string::npos;
       p = doc.find("```toml\n", p)) {
    const std::size_t b = p + 8, e = doc.find("```", b);
    blocks.push_back(doc.substr(b, e - b));
    p = e + 3;
  }
  ASSERT_EQ(blocks.size(), 2u);
  const fs::path dir = icestab::testing::TempDir("icestab_campaign_file_test");
  const fs::path cwd = fs::current_path();
  fs::current_path(kSource);  // the example names campaigns/aircraft/... relative to the root
  std::ofstream(dir / "worked.toml") << blocks[0];
  std::ofstream(dir / "worked2.toml") << blocks[0] + blocks[1];
  const Campaign one = LoadCampaign(dir / "worked.toml");
  const Campaign two = LoadCampaign(dir / "worked2.toml");
  fs::current_path(cwd);
  EXPECT_EQ(one.run_count, 5 * 3 * 50);
  EXPECT_EQ(two.run_count, 2 * 5 * 3 * 50);
  EXPECT_EQ(std::get<ArsLqrSpec>(two.variants[1].scenario.controller).weights_preset, "paper_climb");
}

}  // namespace
}  // namespace icestab
