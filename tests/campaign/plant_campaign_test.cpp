// SPDX-License-Identifier: GPL-3.0-or-later
// The plant and the design model in campaigns (docs/plant.md): design-model readings expand
// into paired variants, dispersions are drawn per initial condition with the requested laws,
// and the stores are the same bytes for any thread count.
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "support/temp_dir.hpp"

#include "icestab/campaign/dispersions.hpp"
#include "icestab/campaign/engine.hpp"
#include "icestab/campaign/frozen_format.hpp"
#include "icestab/campaign/results_reader.hpp"
#include "icestab/common/csv.hpp"
#include "icestab/common/io.hpp"

namespace icestab {
namespace {

namespace fs = std::filesystem;
const fs::path kSource(ICESTAB_SOURCE_DIR);

fs::path Write(const std::string& name, const std::string& text) {
  const fs::path p = icestab::testing::TempDir("plant_campaign") / name;
  fs::create_directories(p.parent_path());
  std::ofstream(p) << text;
  return p;
}

std::string Header(int ics) {
  return "name = \"robust\"\n"
         "aircraft = \"" + (kSource / "campaigns/aircraft/twin_otter.toml").string() + "\"\n"
         "seed = 17\n"
         "[trim]\naltitude_m = 1713.0\nairspeed_mps = 57.303\n"
         "[reference]\nh_ref = 1800.0\nu_ref = 57.25\n"
         "[simulation]\nt_end = 20.0\n"
         "[icing]\nkappa = [1.0, 3.0]\n"
         "[initial_conditions]\ncount = " + std::to_string(ics) + "\n"
         "h = { distribution = \"uniform\", min = -5.0, max = 5.0 }\n"
         "q_deg_s = { distribution = \"normal\", sigma = 0.5 }\n"
         "[record]\nfrozen = \"all\"\n";
}

const char* kDesignModels =
    "[controller]\ntype = \"ars_lqr\"\nsteps = 3\n"
    "[[controller.design_model]]\nlabel = \"exact\"\n"
    "[[controller.design_model]]\nlabel = \"est1\"\nice = \"estimated\"\n"
    "[[controller.design_model]]\nlabel = \"none\"\nice = \"none\"\n";

const char* kPlant =
    "[plant.dispersions]\n"
    "aero = { distribution = \"normal\", sigma = 0.05 }\n"
    "ice_delta = { distribution = \"uniform\", half_width = 0.3 }\n"
    "mass = { distribution = \"uniform\", half_width = 0.05 }\n"
    "ice_onset_s = { distribution = \"normal\", sigma = 0.5 }\n"
    "[plant.actuators]\nelevator_tau_s = 0.05\nelevator_rate_deg_s = 40.0\n"
    "throttle_tau_s = 1.0\nthrottle_rate_per_s = 0.5\n"
    "[plant.sensors.noise]\nh_m = 0.2\nq_deg_s = 0.05\n"
    "[plant.sensors.rate_noise]\nwdot_mps2 = 0.02\n"
    "[plant.turbulence]\nintensity = \"light\"\n";

// Each run's bytes of frozen.bin, by frozen.idx.
std::map<std::int64_t, std::string> FrozenBlobs(const fs::path& dir) {
  const std::string bin = ReadFile(dir / "frozen.bin");
  const CsvTable idx = CsvTable::Read(dir / "frozen.idx");
  std::map<std::int64_t, std::string> out;
  for (std::size_t r = 0; r < idx.records().size(); ++r) {
    const auto& rec = idx.records()[r];
    out[std::stoll(rec[idx.Column("run_id")])] =
        bin.substr(std::stoull(rec[idx.Column("offset")]), std::stoull(rec[idx.Column("bytes")]));
  }
  return out;
}

CampaignOutcome RunInto(const Campaign& c, const fs::path& out, int threads) {
  fs::remove_all(out);
  EngineOptions o;
  o.out = out;
  o.threads = threads;
  return RunCampaign(c, o);
}

TEST(PlantCampaign, DesignModelReadingsExpandIntoPairedVariants) {
  const Campaign c = LoadCampaign(Write("dm.toml", Header(3) + kDesignModels));
  ASSERT_EQ(c.variants.size(), 3u);
  EXPECT_EQ(c.variants[0].scenario.name, "robust.exact");
  EXPECT_EQ(c.variants[2].scenario.name, "robust.none");
  EXPECT_EQ(std::get<ArsLqrSpec>(c.variants[2].scenario.controller).design_model.ice,
            DesignIce::kNone);
  EXPECT_EQ(c.run_count, 3 * 2 * 3);
  const fs::path out = icestab::testing::TempDir("plant_campaign") / "dm_out";
  ASSERT_TRUE(RunInto(c, out, 2).complete);
  const ResultsReader reader(out);
  const std::vector<RunRow>& rows = reader.runs();
  std::map<std::int64_t, std::string> blobs = FrozenBlobs(out);
  const std::int64_t per_variant = c.RunsOfVariant(0);
  for (std::int64_t i = 0; i < per_variant; ++i) {
    const RunRow& exact = rows[i];
    const RunRow& est1 = rows[i + per_variant];
    const RunRow& none = rows[i + 2 * per_variant];
    // Paired: the same initial condition, κ and N in each variant.
    EXPECT_EQ(exact.delta, none.delta);
    EXPECT_EQ(exact.kappa, none.kappa);
    // Estimated with factor 1 and no delay: the same bytes as exact, but for the name.
    RunRow renamed = est1;
    renamed.run_id = exact.run_id;
    renamed.variant = exact.variant;
    EXPECT_EQ(FormatRunRow(renamed), FormatRunRow(exact));
    EXPECT_FALSE(blobs[exact.run_id].empty());
    EXPECT_EQ(blobs[est1.run_id], blobs[exact.run_id]);
    // No ice knowledge costs more at κ = 3.
    if (exact.kappa == 3.0) {
      EXPECT_GT(none.cost_J, exact.cost_J);
    }
  }
}

TEST(PlantCampaign, DispersedRunsArePairedAcrossVariantsAndThreadCountsGiveTheSameBytes) {
  const Campaign c = LoadCampaign(Write("plant.toml", Header(4) + kDesignModels + kPlant));
  const fs::path one = icestab::testing::TempDir("plant_campaign") / "p1";
  const fs::path two = icestab::testing::TempDir("plant_campaign") / "p2";
  ASSERT_TRUE(RunInto(c, one, 1).complete);
  ASSERT_TRUE(RunInto(c, two, 2).complete);
  for (const char* f : {"runs.csv", "frozen.bin", "frozen.idx"}) {
    EXPECT_EQ(ReadFile(one / f), ReadFile(two / f)) << f;
  }
  const ResultsReader reader(one);
  std::map<int, PlantDispersion> by_ic;
  int computed = 0;
  for (const RunRow& r : reader.runs()) {
    EXPECT_EQ(r.status, "ok") << r.run_id << ": " << r.message;
    auto [it, fresh] = by_ic.emplace(r.ic_index, r.dispersion);
    if (!fresh) {
      const PlantDispersion& d = it->second;
      EXPECT_EQ(d.aero_factor.value, r.dispersion.aero_factor.value) << r.run_id;
      EXPECT_EQ(d.mass_factor, r.dispersion.mass_factor) << r.run_id;
      EXPECT_EQ(d.ice_onset_shift_s, r.dispersion.ice_onset_shift_s) << r.run_id;
    }
    EXPECT_EQ(r.dispersion.iyy_factor, 1.0);  // no law: the nominal value
    for (const FrozenEntry& e : reader.Frozen(r.run_id)) {
      EXPECT_TRUE(e.true_computed);  // actuators: the true loop is never the believed one
      EXPECT_EQ(e.eig_true.size(), 9u);
      computed += e.true_computed;
    }
  }
  EXPECT_EQ(by_ic.size(), 4u);
  EXPECT_NE(by_ic[0].mass_factor, by_ic[1].mass_factor);
  EXPECT_GT(computed, 0);
}

// Sample moments of many draws of one law.
struct Moments {
  double mean = 0.0, sd = 0.0, max_abs = 0.0;
};

template <typename Get>
Moments Draws(const DispersionSpec& spec, int n, Get&& get) {
  double s = 0.0, s2 = 0.0, m = 0.0;
  for (int ic = 0; ic < n; ++ic) {
    const double x = get(DrawDispersion(spec, 99, ic));
    s += x;
    s2 += x * x;
    m = std::max(m, std::abs(x));
  }
  const double mean = s / n;
  return {mean, std::sqrt(s2 / n - mean * mean), m};
}

TEST(Dispersions, DrawsHaveTheRequestedMomentsAndTruncation) {
  constexpr int kN = 40000;
  DispersionSpec spec;
  spec.law(DispersionGroup::kAero) = {DispersionLaw::Kind::kNormal, 0.1, 0.0};
  spec.law(DispersionGroup::kMass) = {DispersionLaw::Kind::kUniform, 0.0, 0.3};
  spec.law(DispersionGroup::kIceOnset) = {DispersionLaw::Kind::kNormal, 2.0, 0.0};
  // A normal truncated at ±3σ has sd σ·√(1 − 6φ(3)/(2Φ(3) − 1)) = 0.98658σ.
  const double kTruncatedSd = 0.98658;
  const Moments aero = Draws(spec, kN, [](const PlantDispersion& d) {
    return d.aero_factor[Aero::kCZalpha] - 1.0;
  });
  EXPECT_NEAR(aero.mean, 0.0, 4.0 * 0.1 / std::sqrt(kN));
  EXPECT_NEAR(aero.sd, 0.1 * kTruncatedSd, 0.01 * 0.1);
  EXPECT_LE(aero.max_abs, 0.3);
  EXPECT_GT(aero.max_abs, 0.25);  // the tails are there, up to the truncation
  const Moments mass = Draws(spec, kN, [](const PlantDispersion& d) { return d.mass_factor - 1.0; });
  EXPECT_NEAR(mass.mean, 0.0, 4.0 * 0.3 / std::sqrt(3.0 * kN));
  EXPECT_NEAR(mass.sd, 0.3 / std::sqrt(3.0), 0.01 * 0.3 / std::sqrt(3.0));
  EXPECT_LE(mass.max_abs, 0.3);
  const Moments onset =
      Draws(spec, kN, [](const PlantDispersion& d) { return d.ice_onset_shift_s; });
  EXPECT_NEAR(onset.sd, 2.0 * kTruncatedSd, 0.02);
  EXPECT_LE(onset.max_abs, 6.0);
  // Each coefficient is drawn independently: two coefficients are uncorrelated.
  double cross = 0.0;
  for (int ic = 0; ic < kN; ++ic) {
    const PlantDispersion d = DrawDispersion(spec, 99, ic);
    cross += (d.aero_factor[Aero::kCZalpha] - 1.0) * (d.aero_factor[Aero::kCmalpha] - 1.0);
  }
  EXPECT_NEAR(cross / kN / (aero.sd * aero.sd), 0.0, 4.0 / std::sqrt(kN));
}

TEST(Dispersions, GroupsDrawFromTheirOwnStreams) {
  DispersionSpec aero_only;
  aero_only.law(DispersionGroup::kAero) = {DispersionLaw::Kind::kNormal, 0.1, 0.0};
  DispersionSpec both = aero_only;
  both.law(DispersionGroup::kMass) = {DispersionLaw::Kind::kUniform, 0.0, 0.1};
  for (int ic = 0; ic < 20; ++ic) {
    const PlantDispersion a = DrawDispersion(aero_only, 5, ic);
    const PlantDispersion b = DrawDispersion(both, 5, ic);
    EXPECT_EQ(a.aero_factor.value, b.aero_factor.value);  // switching mass on moves nothing
    EXPECT_EQ(a.mass_factor, 1.0);
    EXPECT_NE(b.mass_factor, 1.0);
    EXPECT_TRUE(DrawDispersion(DispersionSpec{}, 5, ic).identity());
  }
  EXPECT_NE(NoiseSeed(5, 0), NoiseSeed(5, 1));
}

}  // namespace
}  // namespace icestab
