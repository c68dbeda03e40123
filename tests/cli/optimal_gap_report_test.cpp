// SPDX-License-Identifier: GPL-3.0-or-later
// The controller comparison's J/J* through the icestab command (docs/report.md, "Controller
// comparison"; issue 16 item 3): a small campaign of ARS-LQR, LTV-MPC and AN-NDI with
// `analysis.optimal_bound = true` gets comparison_optimal.csv and the J/J* table in report.md
// and index.html, every number of which is recomputed here from runs.csv; and a run whose J*
// lies above its J (runs.csv edited) is named at the top of the report as a bug.
#include <sys/wait.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <string>
#include <tuple>
#include <vector>

#include <gtest/gtest.h>

#include "icestab/common/csv.hpp"
#include "support/shell.hpp"
#include "support/temp_dir.hpp"

namespace {

namespace fs = std::filesystem;
using Result = icestab::testing::ShellResult;
using icestab::testing::Slurp;
using icestab::CsvNumber;
using icestab::CsvTable;

// icestab with `args`, without the figures (ICESTAB_PYTHON=/bin/false: the tables and pages
// are what is checked, and the figure script would take seconds).
Result RunIcestab(const std::string& args) {
  return icestab::testing::RunShell("ICESTAB_PYTHON=/bin/false " + std::string(ICESTAB_EXE) + " " +
                                    args);
}

// The campaign's store, flown once for the tests of this file.
const fs::path& Store() {
  static const fs::path dir = [] {
    const fs::path d = icestab::testing::TempDir() / "optimal_gap_store";
    fs::remove_all(d);
    const Result r = RunIcestab("run tests/cli/data/optimal_gap_small.toml --threads 2 --out " +
                                d.string());
    EXPECT_EQ(r.exit_code, 0) << r.out;
    return d;
  }();
  return dir;
}

// J/J* of one group as the report must give it, from runs.csv: over the ok runs with a finite
// J* > 0, the min, the nearest-rank median (the ⌈n/2⌉-th smallest), the mean and the max; the
// bounds by status; the runs (any status) with J* above J.
struct Expected {
  std::vector<double> ratios;
  std::map<std::string, int> statuses;
  int runs = 0, failures = 0, above = 0;
};

// (variant, κ as in the CSV: "1", "3", "all") → Expected.
std::map<std::pair<std::string, std::string>, Expected> FromRunsCsv(const fs::path& runs_csv) {
  const CsvTable t = CsvTable::Read(runs_csv);
  const std::size_t variant = t.Column("variant"), kappa = t.Column("kappa"),
                    status = t.Column("status"), cost = t.Column("cost_J"),
                    bound = t.Column("optimal_cost_J"), bound_status = t.Column("optimal_status");
  std::map<std::pair<std::string, std::string>, Expected> out;
  for (std::size_t r = 0; r < t.records().size(); ++r) {
    const auto& row = t.records()[r];
    const double j = CsvNumber(t, r, cost), j_star = CsvNumber(t, r, bound);
    for (const std::string& k : {row[kappa], std::string("all")}) {
      Expected& e = out[{row[variant], k}];
      ++e.runs;
      if (std::isfinite(j_star) && j_star > j * (1.0 + 1e-12)) ++e.above;
      if (row[status] != "ok") {
        ++e.failures;
        continue;
      }
      if (!std::isfinite(j_star) || j_star <= 0.0) continue;
      e.ratios.push_back(j / j_star);
      ++e.statuses[row[bound_status]];
    }
  }
  return out;
}

// comparison_optimal.csv of `report` against runs.csv of `store`; with `bound_below_every_run`
// also that every ratio is ≥ 1 (J* ≤ J, as the bound must be).
void ExpectTableAgreesWithRunsCsv(const fs::path& store, const fs::path& report,
                                  bool bound_below_every_run) {
  auto expected = FromRunsCsv(store / "runs.csv");
  const CsvTable t = CsvTable::Read(report / "comparison_optimal.csv");
  ASSERT_EQ(t.records().size(), expected.size());  // every variant at κ 1, 3 and all
  const auto col = [&t](const char* name) { return t.Column(name); };
  for (std::size_t r = 0; r < t.records().size(); ++r) {
    const auto& row = t.records()[r];
    const auto e = expected.find({row[col("variant")], row[col("kappa")]});
    ASSERT_NE(e, expected.end()) << row[col("variant")] << " " << row[col("kappa")];
    Expected x = e->second;
    SCOPED_TRACE(row[col("variant")] + ", κ = " + row[col("kappa")]);
    ASSERT_FALSE(x.ratios.empty());
    std::sort(x.ratios.begin(), x.ratios.end());
    double sum = 0.0;
    for (double v : x.ratios) sum += v;
    const std::size_t n = x.ratios.size();
    EXPECT_EQ(CsvNumber(t, r, col("runs")), x.runs);
    EXPECT_EQ(CsvNumber(t, r, col("failures")), x.failures);
    EXPECT_EQ(CsvNumber(t, r, col("bound_runs")), static_cast<double>(n));
    EXPECT_EQ(CsvNumber(t, r, col("J_over_optimal_min")), x.ratios.front());
    EXPECT_EQ(CsvNumber(t, r, col("J_over_optimal_median")), x.ratios[(n + 1) / 2 - 1]);
    EXPECT_NEAR(CsvNumber(t, r, col("J_over_optimal_mean")), sum / n, 1e-14 * sum / n);
    EXPECT_EQ(CsvNumber(t, r, col("J_over_optimal_max")), x.ratios.back());
    const int solved = x.statuses["solved"];
    EXPECT_EQ(CsvNumber(t, r, col("bound_solved")), solved);
    EXPECT_EQ(CsvNumber(t, r, col("bound_not_solved")), static_cast<double>(n) - solved);
    EXPECT_EQ(CsvNumber(t, r, col("bound_max_iterations")), x.statuses["max_iterations"]);
    EXPECT_EQ(CsvNumber(t, r, col("bound_line_search_failed")),
              x.statuses["line_search_failed"]);
    EXPECT_EQ(CsvNumber(t, r, col("bound_qp_failed")), x.statuses["qp_failed"]);
    EXPECT_EQ(CsvNumber(t, r, col("bound_above_J")), x.above);
    if (bound_below_every_run) {
      EXPECT_GE(x.ratios.front(), 1.0);
    }
  }
}

TEST(Cli, ReportHasJOverOptimalPerController) {
  const fs::path report = Store() / "report";
  ExpectTableAgreesWithRunsCsv(Store(), report, /*bound_below_every_run=*/true);
  const std::string md = Slurp(report / "report.md");
  EXPECT_NE(md.find("### J/J*: each run against its optimal-cost bound"), std::string::npos);
  EXPECT_NE(md.find("| variant | controller | κ | bounds / ok runs | J/J* min | J/J* median | "
                    "J/J* mean | J/J* max | bound status | J* > J (runs) |"),
            std::string::npos)
      << md;
  for (const char* v : {"ars_lqr", "ltv_mpc", "an_ndi"}) {
    EXPECT_NE(md.find("| " + std::string(v) + " | " + v + " | all | 4/4 |"), std::string::npos)
        << v;
  }
  EXPECT_EQ(md.find("BUG"), std::string::npos);
  const std::string html = Slurp(report / "index.html");
  EXPECT_NE(html.find("<h3>J/J*: each run against its optimal-cost bound</h3>"),
            std::string::npos);
  EXPECT_NE(html.find("comparison_optimal.csv)."), std::string::npos);
}

// runs.csv with run `id`'s optimal_cost_J set to twice its cost_J (cells rewritten through the
// CSV rules; the reader takes any quoting).
void RaiseBoundAboveJ(const fs::path& runs_csv, std::int64_t id) {
  const CsvTable t = CsvTable::Read(runs_csv);
  const std::size_t run_id = t.Column("run_id"), cost = t.Column("cost_J"),
                    bound = t.Column("optimal_cost_J");
  std::string text;
  auto add_row = [&text](const std::vector<std::string>& cells) {
    for (std::size_t c = 0; c < cells.size(); ++c) {
      if (c > 0) text += ',';
      icestab::AppendCsvCell(cells[c], icestab::CsvQuoting::kWhenNeeded, &text);
    }
    text += '\n';
  };
  add_row(t.header());
  bool found = false;
  for (std::size_t r = 0; r < t.records().size(); ++r) {
    std::vector<std::string> cells = t.records()[r];
    if (cells[run_id] == std::to_string(id)) {
      char buf[64];
      std::snprintf(buf, sizeof buf, "%.17g", 2.0 * CsvNumber(t, r, cost));
      cells[bound] = buf;
      found = true;
    }
    add_row(cells);
  }
  ASSERT_TRUE(found);
  std::ofstream(runs_csv, std::ios::binary | std::ios::trunc) << text;
}

TEST(Cli, ReportNamesARunWhoseBoundIsAboveItsJAsABug) {
  const fs::path copy = icestab::testing::TempDir() / "optimal_gap_above";
  fs::remove_all(copy);
  fs::copy(Store(), copy, fs::copy_options::recursive);
  fs::remove_all(copy / "report");
  constexpr std::int64_t kRun = 6;  // ltv_mpc, κ = 3, IC 0 (runs in variant, κ, IC order)
  RaiseBoundAboveJ(copy / "runs.csv", kRun);
  const Result r = RunIcestab("report " + copy.string());
  ASSERT_EQ(r.exit_code, 0) << r.out;
  const std::string md = Slurp(copy / "report" / "report.md");
  EXPECT_NE(md.find("**BUG: the optimal-cost bound lies above the run's own cost J in 1 run "
                    "(run id 6)"),
            std::string::npos)
      << md;
  const std::string html = Slurp(copy / "report" / "index.html");
  EXPECT_NE(html.find("<p class=\"partial\">BUG: the optimal-cost bound lies above"),
            std::string::npos);
  // The group of the run counts it, and its ratio (0.5) is in the table, not hidden.
  ExpectTableAgreesWithRunsCsv(copy, copy / "report", /*bound_below_every_run=*/false);
  const CsvTable t = CsvTable::Read(copy / "report" / "comparison_optimal.csv");
  int above = 0;
  for (std::size_t i = 0; i < t.records().size(); ++i) {
    const auto& row = t.records()[i];
    if (row[t.Column("bound_above_J")] == "0") continue;
    ++above;
    EXPECT_EQ(row[t.Column("variant")], "ltv_mpc");
    EXPECT_TRUE(row[t.Column("kappa")] == "3" || row[t.Column("kappa")] == "all");
    EXPECT_EQ(CsvNumber(t, i, t.Column("J_over_optimal_min")), 0.5);
  }
  EXPECT_EQ(above, 2);
}

}  // namespace
