// SPDX-License-Identifier: GPL-3.0-or-later
// Quantile summaries, envelopes (against a brute-force computation over a small campaign),
// the step table's normalization (on a hand-made store), and the partial report.
#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <random>
#include <sstream>
#include <vector>

#include <gtest/gtest.h>

#include "support/temp_dir.hpp"

#include "icestab/analysis/clouds.hpp"
#include "icestab/analysis/comparison.hpp"
#include "icestab/analysis/envelope.hpp"
#include "icestab/analysis/quantile_sketch.hpp"
#include "icestab/analysis/step_table.hpp"
#include "icestab/campaign/engine.hpp"
#include "icestab/common/csv.hpp"
#include "icestab/common/io.hpp"
#include "icestab/report/report.hpp"

namespace icestab {
namespace {

namespace fs = std::filesystem;
const fs::path kSource(ICESTAB_SOURCE_DIR);

double NearestRank(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  if (q <= 0) return v.front();
  const std::size_t k = static_cast<std::size_t>(std::ceil(q * v.size()));
  return v[std::max<std::size_t>(k, 1) - 1];
}

TEST(QuantileSketch, ExactUpToCapacity) {
  std::mt19937_64 rng(3);
  std::normal_distribution<double> n;
  std::vector<double> v;
  QuantileSketch s(512);
  for (int i = 0; i < 500; ++i) {
    v.push_back(n(rng));
    s.Add(v.back());
  }
  ASSERT_TRUE(s.exact());
  for (double q : {0.0, 0.05, 0.5, 0.95, 1.0}) EXPECT_EQ(s.Quantile(q), NearestRank(v, q)) << q;
}

TEST(QuantileSketch, RankErrorWithinItsBoundBeyondCapacity) {
  std::mt19937_64 rng(4);
  std::uniform_real_distribution<double> u;
  std::vector<double> v;
  QuantileSketch s(512);
  const int n = 200000;
  for (int i = 0; i < n; ++i) {
    v.push_back(u(rng));
    s.Add(v.back());
  }
  EXPECT_FALSE(s.exact());
  std::sort(v.begin(), v.end());
  const double bound = std::ceil(std::log2(n / 512.0)) / 512.0;  // rank error / n
  for (double q : {0.05, 0.25, 0.5, 0.75, 0.95}) {
    const double x = s.Quantile(q);
    const double rank = static_cast<double>(std::lower_bound(v.begin(), v.end(), x) - v.begin()) / n;
    EXPECT_LE(std::abs(rank - q), bound) << q;
  }
  EXPECT_EQ(s.min(), v.front());
  EXPECT_EQ(s.max(), v.back());
  EXPECT_EQ(s.count(), static_cast<std::uint64_t>(n));
}

TEST(QuantileSketch, MergeInAFixedOrderIsDeterministic) {
  QuantileSketch a, b, c, d;
  for (int i = 0; i < 3000; ++i) {
    (i % 2 ? a : b).Add(std::sin(i * 0.37));
    (i % 2 ? c : d).Add(std::sin(i * 0.37));
  }
  a.Merge(b);
  c.Merge(d);
  for (double q : {0.05, 0.5, 0.95}) EXPECT_EQ(a.Quantile(q), c.Quantile(q));
  EXPECT_EQ(a.count(), 3000u);
}

// This test process's own folder (removed at exit), so that concurrent test runs do not collide.
const fs::path& Root() { return icestab::testing::TempDir(); }

fs::path SmokeStore(const std::string& name, std::int64_t stop_after = -1) {
  const fs::path dir = Root() / name;
  fs::remove_all(dir);
  EngineOptions o;
  o.out = dir;
  o.threads = 2;
  o.stop_after = stop_after;
  RunCampaign(LoadCampaign(kSource / "campaigns/smoke.toml"), o);
  return dir;
}

TEST(Envelope, EqualsABruteForceComputationOverTheStore) {
  const fs::path dir = SmokeStore("envelope");
  const ResultsReader store(dir);
  const std::vector<GroupEnvelope> env = ComputeEnvelopes(store);
  // Brute force: every value of every (group, t), sorted.
  std::map<std::tuple<double, int, std::int64_t>, std::vector<double>> abscissa, margin;
  std::map<std::tuple<double, int>, double> worst;
  for (const RunRow& r : store.runs()) {
    for (const FrozenEntry& f : store.Frozen(r.run_id)) {
      abscissa[{r.kappa, r.steps, std::llround(f.t * 1e6)}].push_back(f.closed_abscissa);
      margin[{r.kappa, r.steps, std::llround(f.t * 1e6)}].push_back(f.certificate_margin);
      auto [it, fresh] = worst.try_emplace({r.kappa, r.steps}, f.certificate_margin);
      if (!fresh) it->second = std::min(it->second, f.certificate_margin);
    }
  }
  ASSERT_EQ(env.size(), 4u);  // 2 κ × 2 N, one loop
  std::size_t cells = 0;
  for (const GroupEnvelope& g : env) {
    EXPECT_EQ(g.runs, 4);
    EXPECT_EQ(g.worst_margin, (worst[{g.key.kappa, g.key.steps}]));
    for (const EnvelopeRow& row : g.rows) {
      const auto key = std::make_tuple(g.key.kappa, g.key.steps, std::llround(row.t * 1e6));
      const std::vector<double>& a = abscissa.at(key);
      EXPECT_EQ(row.cl_abscissa.n, a.size());
      EXPECT_EQ(row.cl_abscissa.min, *std::min_element(a.begin(), a.end()));
      EXPECT_EQ(row.cl_abscissa.max, *std::max_element(a.begin(), a.end()));
      EXPECT_EQ(row.cl_abscissa.median, NearestRank(a, 0.5));
      EXPECT_EQ(row.cl_abscissa.p05, NearestRank(a, 0.05));
      EXPECT_EQ(row.cl_abscissa.p95, NearestRank(a, 0.95));
      EXPECT_EQ(row.margin.median, NearestRank(margin.at(key), 0.5));
      EXPECT_EQ(row.fraction_stable,
                static_cast<double>(std::count_if(a.begin(), a.end(), [](double x) { return x < 0; })) /
                    a.size());
      ++cells;
    }
  }
  EXPECT_EQ(cells, abscissa.size());
}

TEST(Clouds, EveryEigenvalueInsideItsGroupsHullAndEveryVertexAnEigenvalue) {
  const fs::path dir = SmokeStore("clouds");
  const ResultsReader store(dir);
  const std::vector<GroupCloud> clouds = ComputeClouds(store, 30.0);
  ASSERT_EQ(clouds.size(), 8u);  // 2 κ × 2 N × (closed, open)
  for (const GroupCloud& g : clouds) {
    std::vector<std::complex<double>> all;
    for (const RunRow& r : store.runs()) {
      if (r.kappa != g.key.kappa || r.steps != g.key.steps) continue;
      for (const FrozenEntry& f : store.Frozen(r.run_id)) {
        for (const auto& e : g.closed ? f.eig_closed : f.eig_plant) all.emplace_back(e.real(), e.imag());
      }
    }
    const CloudHull& h = g.hulls.front();
    ASSERT_EQ(h.window, "all");
    EXPECT_EQ(h.points, all.size());
    ASSERT_GE(h.vertices.size(), 3u);
    for (const std::complex<double>& v : h.vertices) {
      EXPECT_NE(std::find(all.begin(), all.end(), v), all.end()) << "vertex " << v;
    }
    const std::size_t n = h.vertices.size();
    for (const std::complex<double>& p : all) {
      for (std::size_t i = 0; i < n; ++i) {
        const std::complex<double> a = h.vertices[i], b = h.vertices[(i + 1) % n];
        const double cross = (b.real() - a.real()) * (p.imag() - a.imag()) -
                             (b.imag() - a.imag()) * (p.real() - a.real());
        ASSERT_GE(cross, -1e-9 * (1 + std::abs(p))) << p << " outside edge " << i;
      }
    }
    // The rightmost vertex is the cloud's spectral abscissa.
    double right = -1e300;
    for (const auto& p : all) right = std::max(right, p.real());
    EXPECT_EQ(h.rightmost.real(), right);
    // Window hulls partition the points.
    std::uint64_t in_windows = 0;
    for (std::size_t w = 1; w < g.hulls.size(); ++w) in_windows += g.hulls[w].points;
    EXPECT_EQ(in_windows, h.points);
  }
}

TEST(Clouds, StabilityMapHullsEncloseTheStableInitialConditions) {
  const fs::path dir = SmokeStore("stability");
  const ResultsReader store(dir);
  const std::vector<StabilityHull> map = ComputeStabilityMap(store.runs());
  // smoke perturbs dh, du, dα and dq (4 dims → 6 pairs) for each of its 4 (κ, N) groups.
  EXPECT_EQ(map.size(), 24u);
  for (const StabilityHull& h : map) {
    EXPECT_EQ(h.total, 4);
    EXPECT_EQ(h.stable, 4);  // the smoke runs are all stable
    EXPECT_LE(h.vertices.size(), 4u);
    EXPECT_GE(h.vertices.size(), 3u);
  }
}

RunRow Row(std::int64_t id, int ic, int steps, double j, double margin = 0.1) {
  RunRow r;
  r.run_id = id;
  r.ic_index = ic;
  r.variant = "v";
  r.kappa = 3.0;
  r.steps = steps;
  r.status = "ok";
  r.cost_J = j;
  r.min_certificate_margin = margin;
  r.n_redesigns = 1000 / steps;
  return r;
}

TEST(StepTable, NormalizationIsPairedByInitialCondition) {
  // Two ICs: IC 0 costs 100 at N = 3, IC 1 costs 1000; N = 10 costs 1.01× each IC, N = 30
  // 1.10×, and N = 1 0.99× with one unstable run.
  std::vector<RunRow> rows = {Row(0, 0, 3, 100), Row(1, 1, 3, 1000), Row(2, 0, 10, 101),
                              Row(3, 1, 10, 1010), Row(4, 0, 30, 110), Row(5, 1, 30, 1100),
                              Row(6, 0, 1, 99), Row(7, 1, 1, 990, -0.5)};
  const std::map<std::int64_t, double> wall = {{0, 0.002}, {1, 0.004}};
  const StepTable t = ComputeStepTable(rows, wall, 0.02);
  std::map<int, StepRow> by;
  for (const StepRow& r : t.rows) by[r.steps] = r;
  EXPECT_DOUBLE_EQ(by[10].j_over_n3, 1.01);   // paired mean of 1.01 and 1.01
  EXPECT_DOUBLE_EQ(by[30].j_over_n3, 1.10);
  EXPECT_DOUBLE_EQ(by[1].j_over_n3, 0.99);
  EXPECT_DOUBLE_EQ(by[3].j_mean, 550.0);
  EXPECT_DOUBLE_EQ(by[10].j_over_best, 1.01 / 0.99);  // best N by mean J is N = 1
  EXPECT_DOUBLE_EQ(by[1].stable_fraction, 0.5);
  EXPECT_DOUBLE_EQ(by[1].worst_margin, -0.5);
  ASSERT_TRUE(by[10].paper_over_n3.has_value());
  EXPECT_DOUBLE_EQ(*by[10].paper_over_n3, 61436.0 / 59900.0);
  EXPECT_DOUBLE_EQ(by[3].wall_ms_per_run, 3.0);
  ASSERT_EQ(t.recommendations.size(), 1u);
  // N = 1 is unstable; N = 3 is within 2% of the best (1/0.99 = 1.0101), N = 10 is not
  // (1.0202), so the largest qualifying N is 3.
  EXPECT_EQ(t.recommendations[0].steps, 3);
  EXPECT_NE(t.recommendations[0].reason.find("N = 3"), std::string::npos);
}

TEST(StepTable, RequiringTheLtvCertificateTakesTheLargestCertifiedStep) {
  // Costs within 1% at N = 3, 10, 30 (all stable); N = 3 and 10 certified in both ICs, N = 30
  // in one; a run without the analysis (ltv_certified "") counts as not certified.
  std::vector<RunRow> rows = {Row(0, 0, 3, 100),  Row(1, 1, 3, 100),  Row(2, 0, 10, 100),
                              Row(3, 1, 10, 100), Row(4, 0, 30, 100), Row(5, 1, 30, 100)};
  const double r_bound[] = {-0.5, -0.4, -0.1, -0.2, -0.3, 0.7};
  const double growth[] = {1.5, 2.0, 3.0, 1.0, 0.5, 40.0};
  for (std::size_t i = 0; i < rows.size(); ++i) {
    rows[i].ltv_certified = r_bound[i] < 0 ? "true" : "false";
    rows[i].ltv_rate_bound = r_bound[i];
    rows[i].ltv_max_window_growth = growth[i];
  }
  const StepTable plain = ComputeStepTable(rows, {}, 0.02);
  const StepTable required = ComputeStepTable(rows, {}, 0.02, true);
  ASSERT_EQ(plain.recommendations.size(), 1u);
  EXPECT_TRUE(plain.has_ltv);
  EXPECT_EQ(plain.recommendations[0].steps, 30);
  EXPECT_EQ(required.recommendations[0].steps, 10);
  EXPECT_NE(
      required.recommendations[0].reason.find("without report.require_ltv_certificate: N = 30"),
      std::string::npos)
      << required.recommendations[0].reason;
  std::map<int, StepRow> by;
  for (const StepRow& r : plain.rows) by[r.steps] = r;
  EXPECT_DOUBLE_EQ(by[30].ltv_certified_fraction, 0.5);
  EXPECT_DOUBLE_EQ(by[3].ltv_certified_fraction, 1.0);
  EXPECT_DOUBLE_EQ(by[30].worst_ltv_rate_bound, 0.7);
  EXPECT_DOUBLE_EQ(by[10].worst_ltv_rate_bound, -0.1);
  EXPECT_DOUBLE_EQ(by[30].worst_ltv_window_growth, 40.0);
  EXPECT_DOUBLE_EQ(by[10].worst_ltv_window_growth, 3.0);
  // No N with every run certified: none recommended, and the reason says so.
  rows[0].ltv_certified = rows[2].ltv_certified = "false";
  rows[4].ltv_certified = "";
  const StepTable none = ComputeStepTable(rows, {}, 0.02, true);
  EXPECT_EQ(none.recommendations[0].steps, 0);
  EXPECT_NE(none.recommendations[0].reason.find("no step has all runs stable and certified"),
            std::string::npos)
      << none.recommendations[0].reason;
  EXPECT_NE(none.recommendations[0].reason.find("without the requirement: N = 30"),
            std::string::npos);
  std::map<int, StepRow> by_none;
  for (const StepRow& r : none.rows) by_none[r.steps] = r;
  EXPECT_DOUBLE_EQ(by_none[30].ltv_certified_fraction, 0.0);  // "" and "false": 0 of 2
}

TEST(StepTable, WithoutTheLtvAnalysisItsColumnsAreNaN) {
  std::vector<RunRow> rows = {Row(0, 0, 3, 100), Row(1, 1, 3, 100)};
  for (RunRow& r : rows) r.ltv_rate_bound = r.ltv_max_window_growth = std::nan("");
  const StepTable t = ComputeStepTable(rows, {}, 0.02);
  EXPECT_FALSE(t.has_ltv);
  EXPECT_TRUE(std::isnan(t.rows[0].ltv_certified_fraction));
  EXPECT_TRUE(std::isnan(t.rows[0].worst_ltv_rate_bound));
  EXPECT_EQ(t.recommendations[0].steps, 3);
  EXPECT_EQ(t.recommendations[0].reason.find("time-varying"), std::string::npos);
}

TEST(StepTable, JOverTheOptimalBoundIsTheMeanAndMaxOfPerRunRatios) {
  // N = 3: J 100 and 300 against J* 20 and 50 (ratios 5 and 6); N = 10: one run with J*, one
  // whose bound failed (NaN, skipped). Without any bound the columns are NaN and absent.
  std::vector<RunRow> rows = {Row(0, 0, 3, 100), Row(1, 1, 3, 300), Row(2, 0, 10, 120),
                              Row(3, 1, 10, 310)};
  const double optimal[] = {20.0, 50.0, 20.0, std::nan("")};
  for (std::size_t i = 0; i < rows.size(); ++i) {
    rows[i].optimal_cost_J = optimal[i];
    rows[i].optimal_status = std::isnan(optimal[i]) ? "bad_input" : "solved";
  }
  const StepTable t = ComputeStepTable(rows, {}, 0.02);
  EXPECT_TRUE(t.has_optimal);
  std::map<int, StepRow> by;
  for (const StepRow& r : t.rows) by[r.steps] = r;
  EXPECT_DOUBLE_EQ(by[3].j_over_optimal_mean, 5.5);
  EXPECT_DOUBLE_EQ(by[3].j_over_optimal_max, 6.0);
  EXPECT_DOUBLE_EQ(by[10].j_over_optimal_mean, 6.0);
  EXPECT_DOUBLE_EQ(by[10].j_over_optimal_max, 6.0);
  const StepTable plain = ComputeStepTable({Row(0, 0, 3, 100)}, {}, 0.02);
  EXPECT_FALSE(plain.has_optimal);
  EXPECT_TRUE(std::isnan(plain.rows[0].j_over_optimal_mean));
}

TEST(Report, PartialStoreGivesAReportMarkedPartialWithItsCounts) {
  const fs::path dir = SmokeStore("partial", 6);
  const ReportOutcome r = WriteReport(dir, dir / "report");
  EXPECT_TRUE(r.partial);
  EXPECT_EQ(r.runs_done, 6);
  EXPECT_EQ(r.runs_total, 16);
  std::ifstream in(dir / "report" / "report.md");
  std::stringstream md;
  md << in.rdbuf();
  EXPECT_NE(md.str().find("PARTIAL RESULTS: 6 of 16 runs done"), std::string::npos);
  EXPECT_TRUE(fs::exists(dir / "report" / "envelopes.csv"));
  EXPECT_TRUE(fs::exists(dir / "report" / "step_table.csv"));
}

// The step table's J/J(3) column in report.md, one value per row of the table.
std::vector<double> MarkdownStepColumn(const std::string& md, const std::string& heading) {
  std::istringstream in(md.substr(md.find("| variant | κ | N | runs | J mean")));
  std::string line;
  std::getline(in, line);
  std::vector<std::string> headings;
  for (std::size_t a = 1, b; (b = line.find(" |", a + 1)) != std::string::npos; a = b + 2) {
    headings.push_back(line.substr(a + 1, b - a - 1));
  }
  const std::size_t column =
      std::find(headings.begin(), headings.end(), heading) - headings.begin();
  std::vector<double> values;
  std::getline(in, line);  // |---|
  while (std::getline(in, line) && line.rfind("| ", 0) == 0) {
    std::vector<std::string> cells;
    for (std::size_t a = 1, b; (b = line.find(" |", a + 1)) != std::string::npos; a = b + 2) {
      cells.push_back(line.substr(a + 1, b - a - 1));
    }
    values.push_back(column < cells.size() ? std::strtod(cells[column].c_str(), nullptr)
                                            : std::numeric_limits<double>::quiet_NaN());
  }
  return values;
}

TEST(Report, EveryTableReadsBackWithTheAnalysesValues) {
  const fs::path dir = SmokeStore("tables");
  WriteReport(dir, dir / "report");
  // Every CSV of the report parses (one cell per column in every record).
  int csv_files = 0;
  for (const fs::directory_entry& e : fs::directory_iterator(dir / "report")) {
    if (e.path().extension() != ".csv") continue;
    EXPECT_NO_THROW(CsvTable::Read(e.path())) << e.path();
    ++csv_files;
  }
  EXPECT_GE(csv_files, 10);
  // The step table, recomputed here from the store, against step_table.csv, recommendations.csv
  // and report.md.
  const ResultsReader store(dir);
  std::vector<RunRow> lqr;
  for (const RunRow& r : store.runs()) {
    if (r.controller == "ars_lqr") lqr.push_back(r);
  }
  const StepTable steps = ComputeStepTable(lqr, ReadTimings(dir), 0.02);
  ASSERT_GE(steps.rows.size(), 2u);
  const CsvTable csv = CsvTable::Read(dir / "report" / "step_table.csv");
  ASSERT_EQ(csv.records().size(), steps.rows.size());
  for (std::size_t i = 0; i < steps.rows.size(); ++i) {
    const StepRow& r = steps.rows[i];
    EXPECT_EQ(csv.records()[i][csv.Column("variant")], r.variant);
    EXPECT_EQ(CsvNumber(csv, i, csv.Column("kappa")), r.kappa);
    EXPECT_EQ(CsvInteger(csv, i, csv.Column("steps")), r.steps);
    EXPECT_EQ(CsvNumber(csv, i, csv.Column("J_mean")), r.j_mean);
    EXPECT_EQ(CsvNumber(csv, i, csv.Column("J_over_N3")), r.j_over_n3);
    EXPECT_EQ(CsvNumber(csv, i, csv.Column("stable_fraction")), r.stable_fraction);
  }
  const CsvTable recs = CsvTable::Read(dir / "report" / "recommendations.csv");
  ASSERT_EQ(recs.records().size(), steps.recommendations.size());
  for (std::size_t i = 0; i < recs.records().size(); ++i) {
    EXPECT_EQ(recs.records()[i][recs.Column("reason")], steps.recommendations[i].reason);
  }
  std::ifstream in(dir / "report" / "report.md");
  std::stringstream md;
  md << in.rdbuf();
  const std::vector<double> shown = MarkdownStepColumn(md.str(), "J/J(3)");
  ASSERT_EQ(shown.size(), steps.rows.size());
  constexpr double kFiveDigits = 1e-4;  // report.md shows 5 significant digits
  for (std::size_t i = 0; i < shown.size(); ++i) {
    EXPECT_NEAR(shown[i], steps.rows[i].j_over_n3, kFiveDigits * steps.rows[i].j_over_n3) << i;
  }
}

fs::path ComparisonStore(const std::string& name) {
  const fs::path dir = Root() / name;
  fs::remove_all(dir);
  EngineOptions o;
  o.out = dir;
  o.threads = 2;
  RunCampaign(LoadCampaign(kSource / "campaigns/smoke_comparison.toml"), o);
  return dir;
}

TEST(Comparison, PairsRunsByInitialConditionAndKappa) {
  const fs::path dir = ComparisonStore("comparison");
  const ResultsReader store(dir);
  ASSERT_EQ(store.runs().size(), 16u);
  const ControllerComparison c = CompareControllers(store.runs());
  ASSERT_TRUE(c.applies());
  EXPECT_EQ(c.reference, "ars_lqr");
  ASSERT_EQ(c.pairs.size(), 3u);  // κ = 1, κ = 3, all
  const auto& metrics = ComparedMetrics();
  std::size_t effort_t = 0;
  while (std::string(metrics[effort_t].name) != "effort_t") ++effort_t;
  for (const PairedDifference& p : c.pairs) {
    // By hand from the rows: the an_ndi run minus the ars_lqr run of the same (ic, κ).
    std::vector<double> diffs;
    int better = 0;
    for (const RunRow& a : store.runs()) {
      if (a.variant != "an_ndi" || (!std::isnan(p.kappa) && a.kappa != p.kappa)) continue;
      for (const RunRow& r : store.runs()) {
        if (r.variant == "ars_lqr" && r.ic_index == a.ic_index && r.kappa == a.kappa) {
          ASSERT_EQ(r.delta, a.delta);  // the same initial condition
          ASSERT_EQ(r.controller, "ars_lqr");
          ASSERT_EQ(a.controller, "an_ndi");
          diffs.push_back(a.metrics.effort_t - r.metrics.effort_t);
          better += r.metrics.effort_t < a.metrics.effort_t ? 1 : 0;
        }
      }
    }
    std::sort(diffs.begin(), diffs.end());
    ASSERT_EQ(p.pairs, static_cast<int>(diffs.size()));
    EXPECT_EQ(p.pairs, std::isnan(p.kappa) ? 8 : 4);
    // Nearest rank: the ⌈n/2⌉-th smallest, the first and the last at 5% and 95% of n ≤ 20.
    EXPECT_EQ(p.difference[effort_t].median, diffs[(diffs.size() + 1) / 2 - 1]);
    EXPECT_EQ(p.difference[effort_t].p05, diffs.front());
    EXPECT_EQ(p.difference[effort_t].p95, diffs.back());
    EXPECT_DOUBLE_EQ(p.reference_better[effort_t], static_cast<double>(better) / p.pairs);
  }
}

TEST(Comparison, EachVariantAgainstTheNearestArsLqrVariantBeforeIt) {
  // Two flights in one file: [climb_lqr, climb_ndi, cruise_lqr, cruise_ndi], 2 ICs each.
  std::vector<RunRow> rows;
  const char* variants[] = {"climb_lqr", "climb_ndi", "cruise_lqr", "cruise_ndi"};
  std::int64_t id = 0;
  for (int v = 0; v < 4; ++v) {
    for (int ic = 0; ic < 2; ++ic) {
      RunRow r;
      r.run_id = id++;
      r.ic_index = ic;
      r.variant = variants[v];
      r.controller = v % 2 == 0 ? "ars_lqr" : "an_ndi";
      r.kappa = 3.0;
      r.steps = v % 2 == 0 ? 3 : 1;
      r.status = "ok";
      r.cost_J = 100.0 * v + ic;  // differences: 100 (climb), 100 (cruise)
      rows.push_back(r);
    }
  }
  const ControllerComparison c = CompareControllers(rows);
  ASSERT_EQ(c.pairs.size(), 2u);
  EXPECT_EQ(c.pairs[0].variant, "climb_ndi");
  EXPECT_EQ(c.pairs[0].reference, "climb_lqr");
  EXPECT_EQ(c.pairs[1].variant, "cruise_ndi");
  EXPECT_EQ(c.pairs[1].reference, "cruise_lqr");
  EXPECT_EQ(c.reference, "per variant");
  for (const PairedDifference& p : c.pairs) {
    EXPECT_EQ(p.pairs, 2);
    EXPECT_EQ(p.difference[0].median, 100.0);  // metric 0 is J
    EXPECT_EQ(p.reference_better[0], 1.0);
  }
}

TEST(Report, ComparisonSectionAndTablesWithSeveralControllers) {
  const fs::path dir = ComparisonStore("comparison_report");
  WriteReport(dir, dir / "report");
  std::ifstream in(dir / "report" / "report.md");
  std::stringstream md;
  md << in.rdbuf();
  EXPECT_NE(md.str().find("## Controller comparison"), std::string::npos);
  EXPECT_NE(md.str().find("### an_ndi vs ars_lqr, κ = all"), std::string::npos);
  // AN-NDI has no frozen-time eigenvalues: said, not left blank.
  EXPECT_NE(md.str().find("AN-NDI and LTV-MPC: they record no frozen-time linear designs"),
            std::string::npos);
  for (const char* f : {"comparison.csv", "comparison_pairs.csv", "comparison_timeseries.csv"}) {
    EXPECT_TRUE(fs::exists(dir / "report" / f)) << f;
  }
  // The step table is about ARS-LQR designs only.
  std::ifstream st(dir / "report" / "step_table.csv");
  std::string line;
  while (std::getline(st, line)) EXPECT_EQ(line.find("an_ndi"), std::string::npos) << line;
  // Time series of initial condition 0 for both controllers at both κ.
  std::ifstream ts(dir / "report" / "comparison_timeseries.csv");
  int rows = -1;
  while (std::getline(ts, line)) ++rows;
  EXPECT_EQ(rows, 4);
}

// One hand-made run of a comparison with the optimal-cost bound J* (runs.csv optimal_cost_J).
RunRow BoundRow(std::int64_t id, const char* variant, const char* controller, double kappa,
                int ic, double cost_J, double optimal_cost_J, const char* optimal_status,
                const char* status = "ok") {
  RunRow r;
  r.run_id = id;
  r.variant = variant;
  r.controller = controller;
  r.kappa = kappa;
  r.ic_index = ic;
  r.steps = 3;
  r.status = status;
  r.cost_J = cost_J;
  r.optimal_cost_J = optimal_cost_J;
  r.optimal_status = optimal_status;
  return r;
}

const VariantSummary& SummaryOf(const ControllerComparison& c, const std::string& variant,
                                double kappa) {
  for (const VariantSummary& s : c.summaries) {
    if (s.variant == variant && (s.kappa == kappa || (std::isnan(s.kappa) && std::isnan(kappa)))) {
      return s;
    }
  }
  throw std::runtime_error("no summary of " + variant);
}

// J/J* per variant and κ (issue 16 item 3), on rows whose ratios are chosen: ARS-LQR at κ = 3
// has J/J* = 7, 2, 3 (ICs 0–2; IC 2's bound stopped at max_iterations) and a failed run whose
// J* is above its J; LTV-MPC at κ = 3 has 1.2, 3 (line_search_failed) and 0.5 — a J* above an
// ok run's J, in the ratio and flagged — and a run without a bound (no_steps, J* NaN); at κ = 1
// one run each, 5 and exactly 1 (J* = J: not above).
TEST(Comparison, JOverOptimalPerVariantAndKappaFromHandMadeRows) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const std::vector<RunRow> rows = {
      BoundRow(0, "lqr", "ars_lqr", 1.0, 0, 50.0, 10.0, "solved"),
      BoundRow(1, "lqr", "ars_lqr", 3.0, 0, 70.0, 10.0, "solved"),
      BoundRow(2, "lqr", "ars_lqr", 3.0, 1, 20.0, 10.0, "solved"),
      BoundRow(3, "lqr", "ars_lqr", 3.0, 2, 30.0, 10.0, "max_iterations"),
      BoundRow(4, "lqr", "ars_lqr", 3.0, 3, 5.0, 8.0, "solved", "stalled"),
      BoundRow(5, "mpc", "ltv_mpc", 1.0, 0, 10.0, 10.0, "solved"),
      BoundRow(6, "mpc", "ltv_mpc", 3.0, 0, 12.0, 10.0, "solved"),
      BoundRow(7, "mpc", "ltv_mpc", 3.0, 1, 18.0, 6.0, "line_search_failed"),
      BoundRow(8, "mpc", "ltv_mpc", 3.0, 2, 4.0, 8.0, "solved"),
      BoundRow(9, "mpc", "ltv_mpc", 3.0, 3, 9.0, nan, "no_steps"),
  };
  const ControllerComparison c = CompareControllers(rows);
  ASSERT_TRUE(c.applies());
  EXPECT_TRUE(c.has_optimal);

  const OptimalGap& lqr3 = SummaryOf(c, "lqr", 3.0).optimal;
  EXPECT_EQ(lqr3.bounds, 3);  // the stalled run is not in the ratio
  EXPECT_DOUBLE_EQ(lqr3.min, 2.0);
  EXPECT_DOUBLE_EQ(lqr3.median, 3.0);
  EXPECT_DOUBLE_EQ(lqr3.mean, 4.0);
  EXPECT_DOUBLE_EQ(lqr3.max, 7.0);
  EXPECT_EQ(lqr3.Solved(), 2);
  EXPECT_EQ(lqr3.NotSolved(), 1);
  EXPECT_EQ(lqr3.statuses, (std::map<std::string, int>{{"max_iterations", 1}, {"solved", 2}}));
  EXPECT_EQ(lqr3.above_run_ids, std::vector<std::int64_t>{4});  // failed, still a bug

  const OptimalGap& mpc3 = SummaryOf(c, "mpc", 3.0).optimal;
  EXPECT_EQ(mpc3.bounds, 3);  // run 9 has no bound
  EXPECT_DOUBLE_EQ(mpc3.min, 0.5);
  EXPECT_DOUBLE_EQ(mpc3.median, 1.2);
  EXPECT_DOUBLE_EQ(mpc3.mean, (0.5 + 1.2 + 3.0) / 3.0);
  EXPECT_DOUBLE_EQ(mpc3.max, 3.0);
  EXPECT_EQ(mpc3.statuses,
            (std::map<std::string, int>{{"line_search_failed", 1}, {"solved", 2}}));
  EXPECT_EQ(mpc3.above_run_ids, std::vector<std::int64_t>{8});

  // All κ: ARS-LQR 2, 3, 5, 7 (median the 2nd smallest: nearest rank ⌈4/2⌉), LTV-MPC 0.5, 1,
  // 1.2, 3.
  const OptimalGap& lqr_all = SummaryOf(c, "lqr", nan).optimal;
  EXPECT_EQ(lqr_all.bounds, 4);
  EXPECT_DOUBLE_EQ(lqr_all.median, 3.0);
  EXPECT_DOUBLE_EQ(lqr_all.mean, 17.0 / 4.0);
  const OptimalGap& mpc_all = SummaryOf(c, "mpc", nan).optimal;
  EXPECT_DOUBLE_EQ(mpc_all.median, 1.0);
  EXPECT_DOUBLE_EQ(mpc_all.min, 0.5);
  EXPECT_TRUE(SummaryOf(c, "mpc", 1.0).optimal.above_run_ids.empty());  // J* = J

  EXPECT_EQ(RunsWithBoundAboveJ(rows), (std::vector<std::int64_t>{4, 8}));
}

TEST(Comparison, BoundAboveRunAllowsJsRoundingOnly) {
  RunRow r = BoundRow(0, "a", "an_ndi", 1.0, 0, 1e5, 1e5 * (1.0 + 1e-13), "solved");
  EXPECT_FALSE(BoundAboveRun(r));
  r.optimal_cost_J = 1e5 * (1.0 + 1e-9);
  EXPECT_TRUE(BoundAboveRun(r));
  r.optimal_cost_J = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(BoundAboveRun(r));
}

TEST(Comparison, WithoutTheBoundNoJOverOptimal) {
  std::vector<RunRow> rows;
  for (int v = 0; v < 2; ++v) {
    RunRow r = BoundRow(v, v == 0 ? "lqr" : "ndi", v == 0 ? "ars_lqr" : "an_ndi", 3.0, 0,
                        10.0, std::numeric_limits<double>::quiet_NaN(), "");
    rows.push_back(r);
  }
  const ControllerComparison c = CompareControllers(rows);
  ASSERT_TRUE(c.applies());
  EXPECT_FALSE(c.has_optimal);
  for (const VariantSummary& s : c.summaries) EXPECT_EQ(s.optimal.bounds, 0);
}

// The part of `md` from the line `from` to the next line starting with `until` (or the end).
std::string Section(const std::string& md, const std::string& from, const std::string& until) {
  const std::size_t a = md.find(from);
  if (a == std::string::npos) return "";
  const std::size_t b = md.find("\n" + until, a + from.size());
  return md.substr(a, b == std::string::npos ? std::string::npos : b + 1 - a);
}

// A store written without the bound gets the controller comparison it had before J/J*: the same
// campaign flown with analysis.optimal_bound = true (the flights do not change: the bound is
// computed after each) gives the same comparison CSVs and the same comparison section once its
// J/J* part is taken out, and the store without it has no J/J* anywhere.
TEST(Report, WithoutTheBoundTheComparisonIsTheBoundStoresWithoutJOverOptimal) {
  const fs::path plain = ComparisonStore("comparison_without_bound");
  const fs::path bound = Root() / "comparison_with_bound";
  fs::remove_all(bound);
  std::string toml = ReadFile(kSource / "campaigns/smoke_comparison.toml");
  const std::size_t record = toml.find("\n[record]");
  ASSERT_NE(record, std::string::npos);
  toml.insert(record, "\n[analysis]\noptimal_bound = true\n");
  const fs::path toml_path = Root() / "smoke_comparison_bound.toml";
  std::ofstream(toml_path) << toml;
  EngineOptions o;
  o.out = bound;
  o.threads = 2;
  RunCampaign(LoadCampaign(toml_path), o);
  {
    // Without the figures (seconds each; the tables and report.md are what is compared).
    const char* python = std::getenv("ICESTAB_PYTHON");
    const std::string saved = python != nullptr ? python : "";
    ::setenv("ICESTAB_PYTHON", "/bin/false", 1);
    WriteReport(plain, plain / "report");
    WriteReport(bound, bound / "report");
    if (python != nullptr) {
      ::setenv("ICESTAB_PYTHON", saved.c_str(), 1);
    } else {
      ::unsetenv("ICESTAB_PYTHON");
    }
  }

  for (const char* f : {"comparison.csv", "comparison_pairs.csv", "comparison_timeseries.csv"}) {
    EXPECT_EQ(ReadFile(plain / "report" / f), ReadFile(bound / "report" / f)) << f;
  }
  EXPECT_FALSE(fs::exists(plain / "report" / "comparison_optimal.csv"));
  ASSERT_TRUE(fs::exists(bound / "report" / "comparison_optimal.csv"));

  const std::string plain_md = ReadFile(plain / "report" / "report.md");
  const std::string bound_md = ReadFile(bound / "report" / "report.md");
  const std::string gap = Section(bound_md, "### J/J*: each run against its optimal-cost bound",
                                  "### ");
  ASSERT_FALSE(gap.empty());
  EXPECT_NE(gap.find("| an_ndi | an_ndi | all | 8/8 |"), std::string::npos) << gap;
  std::string bound_comparison = Section(bound_md, "## Controller comparison", "## ");
  bound_comparison.erase(bound_comparison.find(gap), gap.size());
  const std::string plain_comparison = Section(plain_md, "## Controller comparison", "## ");
  ASSERT_FALSE(plain_comparison.empty());
  EXPECT_EQ(plain_comparison, bound_comparison);
  for (const std::string& text : {plain_md, ReadFile(plain / "report" / "index.html")}) {
    EXPECT_EQ(text.find("J/J*"), std::string::npos);
    EXPECT_EQ(text.find("optimal"), std::string::npos);
  }
}

TEST(Report, NotAResultsDirectoryIsAnError) {
  try {
    WriteReport(Root() / "no_such_results", Root() / "no_report");
    FAIL() << "no error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("is not an icestab results directory"), std::string::npos)
        << e.what();
  }
  EXPECT_FALSE(fs::exists(Root() / "no_report"));
}

}  // namespace
}  // namespace icestab
