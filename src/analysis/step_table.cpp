// SPDX-License-Identifier: GPL-3.0-or-later
#include "icestab/analysis/step_table.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <tuple>

#include "icestab/common/csv.hpp"

namespace icestab {
namespace {

// Nearest-rank quantile of a sorted vector.
double Quantile(const std::vector<double>& sorted, double q) {
  if (sorted.empty()) return std::numeric_limits<double>::quiet_NaN();
  const std::size_t k =
      static_cast<std::size_t>(std::max(1.0, std::ceil(q * static_cast<double>(sorted.size()))));
  return sorted[std::min(k, sorted.size()) - 1];
}

// Folds v into the running minimum `*m`, NaN skipped (NaN until a value comes).
void FoldMin(double v, double* m) {
  if (!std::isnan(v) && (std::isnan(*m) || v < *m)) *m = v;
}
void FoldMax(double v, double* m) {
  if (!std::isnan(v) && (std::isnan(*m) || v > *m)) *m = v;
}

// A run that flew a design: trim_failed and bad_input rows leave their numbers at 0
// (docs/results-format.md), which are no margins.
bool FlewADesign(const RunRow& r) { return r.status != "trim_failed" && r.status != "bad_input"; }

double Mean(const std::vector<double>& v) {
  if (v.empty()) return std::numeric_limits<double>::quiet_NaN();
  double s = 0.0;
  for (double x : v) s += x;
  return s / static_cast<double>(v.size());
}

}  // namespace

const std::map<int, double>& PaperTable9() {
  static const std::map<int, double> t = {{1, 61742},  {2, 59904},  {3, 59900},  {5, 60218},
                                          {8, 60811},  {10, 61436}, {15, 60510}, {20, 61249},
                                          {30, 62377}, {40, 62843}, {50, 64145}, {70, 68051},
                                          {100, 71772}};
  return t;
}

std::map<std::int64_t, double> ReadTimings(const std::filesystem::path& dir) {
  std::map<std::int64_t, double> out;
  const std::filesystem::path path = dir / "timings.csv";
  if (!std::filesystem::exists(path)) return out;  // stores without timings: no cost column
  const CsvTable t = CsvTable::Read(path);
  const std::size_t id = t.Column("run_id"), wall = t.Column("wall_s");
  for (std::size_t r = 0; r < t.records().size(); ++r) {
    out[CsvInteger(t, r, id)] = CsvNumber(t, r, wall);
  }
  return out;
}

StepTable ComputeStepTable(const std::vector<RunRow>& runs,
                           const std::map<std::int64_t, double>& wall_s, double tolerance,
                           bool require_ltv_certificate) {
  // (variant, κ) → N → IC → row
  using GroupKey = std::tuple<std::string, double>;
  std::map<GroupKey, std::map<int, std::map<int, const RunRow*>>> groups;
  for (const RunRow& r : runs) groups[{r.variant, r.kappa}][r.steps][r.ic_index] = &r;
  StepTable table;
  table.require_ltv_certificate = require_ltv_certificate;
  for (const RunRow& r : runs) {
    table.has_ltv = table.has_ltv || !r.ltv_certified.empty();
    table.has_optimal = table.has_optimal || !r.optimal_status.empty();
  }
  for (const auto& [key, by_steps] : groups) {
    // Best N: least mean J.
    int best = 0;
    double best_mean = std::numeric_limits<double>::infinity();
    for (const auto& [n, by_ic] : by_steps) {
      std::vector<double> j;
      for (const auto& [ic, r] : by_ic) j.push_back(r->cost_J);
      const double m = Mean(j);
      if (m < best_mean) {
        best_mean = m;
        best = n;
      }
    }
    const auto n3 = by_steps.find(3);
    StepRecommendation rec{std::get<0>(key), std::get<1>(key), 0, ""};
    int without_requirement = 0;  // the recommendation were the ltv certificate not required
    for (const auto& [n, by_ic] : by_steps) {
      StepRow row;
      row.variant = std::get<0>(key);
      row.kappa = std::get<1>(key);
      row.steps = n;
      std::vector<double> j, to3, tobest, settle, to_optimal;
      int stable = 0;
      row.worst_margin = std::numeric_limits<double>::infinity();
      row.worst_pm_deg = row.worst_delay_margin_s = row.worst_disk_alpha =
          std::numeric_limits<double>::quiet_NaN();
      row.worst_ltv_rate_bound = row.worst_ltv_window_growth =
          std::numeric_limits<double>::quiet_NaN();
      int ltv_computed = 0, ltv_certified = 0;
      double wall = 0.0;
      int timed = 0;
      for (const auto& [ic, r] : by_ic) {
        j.push_back(r->cost_J);
        if (n3 != by_steps.end()) {
          const auto p = n3->second.find(ic);
          if (p != n3->second.end() && p->second->cost_J > 0) to3.push_back(r->cost_J / p->second->cost_J);
        }
        const auto b = by_steps.at(best).find(ic);
        if (b != by_steps.at(best).end() && b->second->cost_J > 0) {
          tobest.push_back(r->cost_J / b->second->cost_J);
        }
        if (r->status == "ok" && r->min_certificate_margin > 0.0) ++stable;
        row.worst_margin = std::min(row.worst_margin, r->min_certificate_margin);
        row.worst_u_err_mps = std::max(row.worst_u_err_mps, r->max_abs_u_err_mps);
        row.worst_h_err_m = std::max(row.worst_h_err_m, r->max_abs_h_err_m);
        settle.push_back(r->settling_time_s);
        if (FlewADesign(*r)) {
          FoldMin(r->min_pm_deg, &row.worst_pm_deg);
          FoldMin(r->min_delay_margin_s, &row.worst_delay_margin_s);
          FoldMin(r->min_disk_alpha, &row.worst_disk_alpha);
        }
        if (!r->ltv_certified.empty()) {
          ++ltv_computed;
          if (r->ltv_certified == "true") ++ltv_certified;
          FoldMax(r->ltv_rate_bound, &row.worst_ltv_rate_bound);
          FoldMax(r->ltv_max_window_growth, &row.worst_ltv_window_growth);
        }
        if (std::isfinite(r->optimal_cost_J) && r->optimal_cost_J > 0.0) {
          to_optimal.push_back(r->cost_J / r->optimal_cost_J);
        }
        row.redesigns_per_run += r->n_redesigns;
        if (const auto w = wall_s.find(r->run_id); w != wall_s.end()) {
          wall += w->second;
          ++timed;
        }
      }
      row.runs = static_cast<int>(by_ic.size());
      std::sort(j.begin(), j.end());
      row.j_mean = Mean(j);
      row.j_median = Quantile(j, 0.5);
      row.j_p95 = Quantile(j, 0.95);
      row.j_over_n3 = n3 != by_steps.end() ? Mean(to3) : std::numeric_limits<double>::quiet_NaN();
      row.j_over_best = Mean(tobest);
      row.j_over_optimal_mean = Mean(to_optimal);
      row.j_over_optimal_max = to_optimal.empty() ? std::numeric_limits<double>::quiet_NaN()
                                                  : *std::max_element(to_optimal.begin(), to_optimal.end());
      if (const auto p = PaperTable9().find(n); p != PaperTable9().end()) {
        row.paper_over_n3 = p->second / PaperTable9().at(3);
      }
      row.stable_fraction = static_cast<double>(stable) / row.runs;
      row.mean_settling_s = Mean(settle);
      row.redesigns_per_run /= row.runs;
      row.wall_ms_per_run = timed > 0 ? 1e3 * wall / timed : std::numeric_limits<double>::quiet_NaN();
      row.ltv_certified_fraction = ltv_computed > 0 ? static_cast<double>(ltv_certified) / row.runs
                                                    : std::numeric_limits<double>::quiet_NaN();
      if (row.stable_fraction == 1.0 && row.j_over_best <= 1.0 + tolerance) {
        without_requirement = n;
        if (!require_ltv_certificate || ltv_certified == row.runs) rec.steps = n;
      }
      table.rows.push_back(row);
    }
    std::ostringstream why;
    why.precision(4);
    if (rec.steps > 0) {
      double ratio = 0.0;
      for (const StepRow& r : table.rows) {
        if (r.variant == rec.variant && r.kappa == rec.kappa && r.steps == rec.steps) ratio = r.j_over_best;
      }
      why << "N = " << rec.steps << " is the largest step whose runs are all stable "
          << (require_ltv_certificate ? "and certified by the time-varying analysis " : "")
          << "and whose cost is within " << 100 * tolerance << "% of the best (N = " << best
          << "), paired by initial condition: J/J(best) = " << ratio;
      if (without_requirement != rec.steps) {
        why << " (without report.require_ltv_certificate: N = " << without_requirement << ")";
      }
    } else if (require_ltv_certificate) {
      why << "no step has all runs stable and certified by the time-varying analysis "
          << "(report.require_ltv_certificate) with a cost within " << 100 * tolerance
          << "% of the best (N = " << best << ")";
      if (without_requirement > 0) {
        why << "; without the requirement: N = " << without_requirement;
      }
    } else {
      why << "no step has all runs stable with a cost within " << 100 * tolerance
          << "% of the best (N = " << best << ")";
    }
    rec.reason = why.str();
    table.recommendations.push_back(rec);
  }
  return table;
}

}  // namespace icestab
