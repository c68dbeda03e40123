// SPDX-License-Identifier: GPL-3.0-or-later
#include "report_tables.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <complex>
#include <cstdio>
#include <initializer_list>
#include <limits>
#include <map>
#include <numbers>
#include <set>
#include <string>

#include "icestab/common/text.hpp"

namespace icestab::report {
namespace {

constexpr const char* kDimNames[kNumIcDims] = {"dh_m", "du_mps", "dalpha_or_dw", "dq_rad_s",
                                               "dtheta_rad"};

Cell Exact(double v) { return Number(v, 17); }
std::string KappaLabel(double k) { return std::isnan(k) ? "all" : FormatExact(k); }

// The key columns variant, κ, N (and loop, when `with_loop`), then `more`.
std::vector<Column> KeyColumns(bool with_loop, std::initializer_list<Column> more) {
  std::vector<Column> columns = {{"variant", "variant"}, {"kappa", "κ"}, {"steps", "N"}};
  if (with_loop) columns.push_back({"loop", "loop"});
  columns.insert(columns.end(), more);
  return columns;
}

// The group key's cells: variant, κ, N, loop.
std::vector<Cell> KeyCells(const GroupKey& k) {
  return {Text(k.variant), Number(k.kappa, 4), Integer(k.steps), Integer(k.loop)};
}

void AddSpread(const Spread& s, std::vector<Cell>* row) {
  for (double v : {s.min, s.p05, s.median, s.p95, s.max}) row->push_back(Exact(v));
}

double MaxAbscissa(const GroupEnvelope& g) {
  double worst = -1e300;
  for (const EnvelopeRow& r : g.rows) worst = std::max(worst, r.cl_abscissa.max);
  return worst;
}

}  // namespace

Table StepTableModel(const StepTable& steps, bool with_margins) {
  using S = Shown;
  std::vector<Column> columns = KeyColumns(false, {{"runs", "runs"},
                                                   {"J_mean", "J mean"},
                                                   {"J_median", "J median"},
                                                   {"J_p95", "J p95"},
                                                   {"J_over_N3", "J/J(3)"},
                                                   {"paper_J_over_N3", "paper J/J(3)"},
                                                   {"J_over_best", "J/J(best)"},
                                                   {"stable_fraction", "stable"},
                                                   {"worst_margin", "worst margin"},
                                                   {"worst_h_err_m", "", S::kCsvOnly},
                                                   {"worst_u_err_mps", "", S::kCsvOnly},
                                                   {"mean_settling_s", "", S::kCsvOnly},
                                                   {"redesigns_per_run", "", S::kCsvOnly},
                                                   {"wall_ms_per_run", "ms/run"}});
  if (with_margins) {
    columns.push_back({"worst_pm_deg", "worst PM (°)"});
    columns.push_back({"worst_delay_margin_s", "worst delay margin (s)"});
    columns.push_back({"worst_disk_alpha", "worst disk α"});
  }
  if (steps.has_optimal) {
    columns.push_back({"J_over_optimal_mean", "J/J* mean"});
    columns.push_back({"J_over_optimal_max", "J/J* max"});
  }
  if (steps.has_ltv) {
    columns.push_back({"ltv_certified_fraction", "LTV certified"});
    columns.push_back({"worst_ltv_rate_bound", "worst r (1/s)"});
    columns.push_back({"worst_ltv_window_growth", "worst window growth"});
  }
  Table t(std::move(columns));
  for (const StepRow& r : steps.rows) {
    std::vector<Cell> row = {Text(r.variant), Number(r.kappa, 4), Integer(r.steps),
                             Integer(r.runs), Number(r.j_mean, 6), Number(r.j_median, 6),
                             Number(r.j_p95, 6), Number(r.j_over_n3, 5),
                             Optional(r.paper_over_n3, 5), Number(r.j_over_best, 5),
                             Percent(r.stable_fraction, 4), Number(r.worst_margin, 3),
                             Exact(r.worst_h_err_m), Exact(r.worst_u_err_mps),
                             Exact(r.mean_settling_s), Exact(r.redesigns_per_run),
                             Number(r.wall_ms_per_run, 3)};
    if (with_margins) {
      row.push_back(Number(r.worst_pm_deg, 4));
      row.push_back(Number(r.worst_delay_margin_s, 4));
      row.push_back(Number(r.worst_disk_alpha, 4));
    }
    if (steps.has_optimal) {
      row.push_back(Number(r.j_over_optimal_mean, 5));
      row.push_back(Number(r.j_over_optimal_max, 5));
    }
    if (steps.has_ltv) {
      row.push_back(std::isnan(r.ltv_certified_fraction) ? Number(r.ltv_certified_fraction, 4)
                                                         : Percent(r.ltv_certified_fraction, 4));
      row.push_back(Number(r.worst_ltv_rate_bound, 4));
      row.push_back(Number(r.worst_ltv_window_growth, 4));
    }
    t.Add(std::move(row));
  }
  return t;
}

Table RecommendationsTable(const StepTable& steps) {
  Table t = Table::CsvOnly({"variant", "kappa", "recommended_steps", "reason"});
  for (const StepRecommendation& r : steps.recommendations) {
    t.Add({Text(r.variant), Exact(r.kappa), Integer(r.steps), Text(r.reason)});
  }
  return t;
}

Table GroupsTable(const std::vector<GroupEnvelope>& envelopes) {
  using S = Shown;
  Table t(KeyColumns(true, {{"runs", "runs"},
                         {"", "max abscissa (any time)", S::kDisplayOnly},
                         {"worst_margin", "worst margin (run, t)"},
                         {"worst_margin_run", "", S::kCsvOnly},
                         {"worst_margin_t", "", S::kCsvOnly},
                         {"least_damping", "least damping ζ (ω rad/s)"},
                         {"least_damped_freq_rad_s", "", S::kCsvOnly},
                         {"least_damped_run", "", S::kCsvOnly},
                         {"least_damped_t", "", S::kCsvOnly}}));
  for (const GroupEnvelope& g : envelopes) {
    std::vector<Cell> row = KeyCells(g.key);
    row.push_back(Integer(g.runs));
    row.push_back(Number(MaxAbscissa(g), 4));
    row.push_back({FormatExact(g.worst_margin), Fixed(g.worst_margin, 4) + " (run " +
                                                    std::to_string(g.worst_margin_run) +
                                                    ", t = " + Fixed(g.worst_margin_t, 4) +
                                                    " s)"});
    row.push_back(Integer(g.worst_margin_run));
    row.push_back(Exact(g.worst_margin_t));
    row.push_back({FormatExact(g.least_damping),
                   Fixed(g.least_damping, 4) + " (" + Fixed(g.least_damped_freq, 4) + ")"});
    row.push_back(Exact(g.least_damped_freq));
    row.push_back(Integer(g.least_damped_run));
    row.push_back(Exact(g.least_damped_t));
    t.Add(std::move(row));
  }
  return t;
}

Table EnvelopesTable(const std::vector<GroupEnvelope>& envelopes) {
  std::vector<std::string> names = {"variant", "kappa", "steps", "loop", "t"};
  for (const char* stat : {"cl_abscissa", "lambda", "margin", "ol_abscissa"}) {
    for (const char* q : {"min", "p05", "median", "p95", "max"}) {
      names.push_back(std::string(stat) + "_" + q);
    }
  }
  for (const char* n : {"fraction_stable", "n", "exact"}) names.push_back(n);
  Table t = Table::CsvOnly(names);
  for (const GroupEnvelope& g : envelopes) {
    for (const EnvelopeRow& r : g.rows) {
      std::vector<Cell> row = KeyCells(g.key);
      row.push_back(Exact(r.t));
      AddSpread(r.cl_abscissa, &row);
      AddSpread(r.lambda, &row);
      AddSpread(r.margin, &row);
      AddSpread(r.ol_abscissa, &row);
      row.push_back(Exact(r.fraction_stable));
      row.push_back(Integer(static_cast<std::int64_t>(r.cl_abscissa.n)));
      row.push_back(Integer(r.cl_abscissa.exact ? 1 : 0));
      t.Add(std::move(row));
    }
  }
  return t;
}

CloudTables MakeCloudTables(const std::vector<GroupCloud>& clouds) {
  const std::vector<std::string> key = {"variant", "kappa", "steps", "loop", "kind"};
  auto with = [&key](std::vector<std::string> more) {
    std::vector<std::string> names = key;
    names.insert(names.end(), more.begin(), more.end());
    return Table::CsvOnly(names);
  };
  CloudTables t{with({"window", "vertex", "re", "im"}),
                with({"window", "points", "vertices", "rightmost_re", "rightmost_im",
                      "least_damped_re", "least_damped_im", "least_damping", "hull_area",
                      "alpha_shape_area", "far_from_convex"}),
                with({"re", "im"}), with({"edge", "re0", "im0", "re1", "im1"})};
  for (const GroupCloud& g : clouds) {
    std::vector<Cell> head = KeyCells(g.key);
    head.push_back(Word(g.closed ? "closed" : "open"));
    auto row = [&head](std::vector<Cell> more) {
      std::vector<Cell> r = head;
      r.insert(r.end(), more.begin(), more.end());
      return r;
    };
    for (const CloudHull& h : g.hulls) {
      for (std::size_t i = 0; i < h.vertices.size(); ++i) {
        t.hulls.Add(row({Word(h.window), Integer(static_cast<std::int64_t>(i)),
                         Exact(h.vertices[i].real()), Exact(h.vertices[i].imag())}));
      }
      const bool all = h.window == "all";
      t.hull_summary.Add(row({Word(h.window), Integer(h.points),
                              Integer(static_cast<std::int64_t>(h.vertices.size())),
                              Exact(h.rightmost.real()), Exact(h.rightmost.imag()),
                              Exact(h.least_damped.real()), Exact(h.least_damped.imag()),
                              Exact(h.least_damping), all ? Exact(g.hull_area) : Empty(),
                              all ? Exact(g.alpha.area) : Empty(),
                              all ? Integer(g.far_from_convex ? 1 : 0) : Empty()}));
    }
    for (const std::complex<double>& z : g.sample) {
      t.points.Add(row({Exact(z.real()), Exact(z.imag())}));
    }
    if (!g.far_from_convex) continue;
    for (std::size_t i = 0; i < g.alpha.edges.size(); ++i) {
      const auto& [a, b] = g.alpha.edges[i];
      t.alpha_shapes.Add(row({Integer(static_cast<std::int64_t>(i)), Exact(a.real()),
                              Exact(a.imag()), Exact(b.real()), Exact(b.imag())}));
    }
  }
  return t;
}

Table IcPointsTable(const std::vector<RunRow>& lqr_runs) {
  std::vector<std::string> names = {"variant", "kappa", "steps", "run_id", "ic_index"};
  names.insert(names.end(), std::begin(kDimNames), std::end(kDimNames));
  names.push_back("stable");
  Table t = Table::CsvOnly(names);
  for (const RunRow& r : lqr_runs) {
    std::vector<Cell> row = {Text(r.variant), Exact(r.kappa), Integer(r.steps),
                             Integer(r.run_id), Integer(r.ic_index)};
    for (double d : r.delta) row.push_back(Exact(d));
    row.push_back(Integer(IsStableRun(r) ? 1 : 0));
    t.Add(std::move(row));
  }
  return t;
}

Table StabilityHullsTable(const std::vector<StabilityHull>& hulls) {
  Table t = Table::CsvOnly({"variant", "kappa", "steps", "x_name", "y_name", "vertex", "x", "y"});
  for (const StabilityHull& h : hulls) {
    for (std::size_t i = 0; i < h.vertices.size(); ++i) {
      t.Add({Text(h.variant), Exact(h.kappa), Integer(h.steps), Word(kDimNames[h.x_dim]),
             Word(kDimNames[h.y_dim]), Integer(static_cast<std::int64_t>(i)),
             Exact(h.vertices[i].real()), Exact(h.vertices[i].imag())});
    }
  }
  return t;
}

ComparisonTables MakeComparisonTables(const ControllerComparison& c,
                                      const std::vector<RunRow>& runs,
                                      const std::filesystem::path& results) {
  const auto& metrics = ComparedMetrics();
  ComparisonTables t{
      Table::CsvOnly({"variant", "controller", "kappa", "runs", "failures", "metric", "p05",
                      "median", "p95"}),
      Table::CsvOnly({"variant", "reference", "kappa", "pairs", "reference_only_failed",
                      "variant_only_failed", "both_failed", "metric", "diff_p05",
                      "diff_median", "diff_p95", "reference_better_fraction"}),
      Table::CsvOnly({"kappa", "ic_index", "run_id", "variant", "controller", "status"})};
  for (const VariantSummary& s : c.summaries) {
    for (std::size_t m = 0; m < metrics.size(); ++m) {
      t.summary.Add({Text(s.variant), Word(s.controller), Word(KappaLabel(s.kappa)),
                     Integer(s.runs), Integer(s.failures), Word(metrics[m].name),
                     Exact(s.metrics[m].p05), Exact(s.metrics[m].median),
                     Exact(s.metrics[m].p95)});
    }
    // The margins (a store with margins; the variants that have them: ARS-LQR's).
    if (s.margin_runs == 0) continue;
    const auto& margin_metrics = MarginMetrics();
    for (std::size_t m = 0; m < margin_metrics.size(); ++m) {
      t.summary.Add({Text(s.variant), Word(s.controller), Word(KappaLabel(s.kappa)),
                     Integer(s.runs), Integer(s.failures), Word(margin_metrics[m].name),
                     Exact(s.margins[m].p05), Exact(s.margins[m].median),
                     Exact(s.margins[m].p95)});
    }
  }
  for (const PairedDifference& p : c.pairs) {
    for (std::size_t m = 0; m < metrics.size(); ++m) {
      t.pairs.Add({Text(p.variant), Text(p.reference), Word(KappaLabel(p.kappa)),
                   Integer(p.pairs), Integer(p.reference_only_failed),
                   Integer(p.variant_only_failed), Integer(p.both_failed),
                   Word(metrics[m].name), Exact(p.difference[m].p05),
                   Exact(p.difference[m].median), Exact(p.difference[m].p95),
                   Exact(p.reference_better[m])});
    }
  }
  // Paired runs whose time series were recorded: (κ, ic) with at least two controllers.
  std::map<std::pair<double, int>, std::vector<const RunRow*>> by_pair;
  for (const RunRow& r : runs) {
    if (r.controller == "open_loop") continue;
    char name[32];
    std::snprintf(name, sizeof name, "run_%08lld.csv", static_cast<long long>(r.run_id));
    if (std::filesystem::exists(results / "timeseries" / name)) {
      by_pair[{r.kappa, r.ic_index}].push_back(&r);
    }
  }
  for (const auto& [key, rows] : by_pair) {
    std::set<std::string> controllers;
    for (const RunRow* r : rows) controllers.insert(r->controller);
    if (controllers.size() < 2) continue;
    for (const RunRow* r : rows) {
      t.timeseries.Add({Exact(key.first), Integer(key.second), Integer(r->run_id),
                        Text(r->variant), Word(r->controller), Word(r->status)});
    }
  }
  return t;
}

Table OptimalGapTable(const ControllerComparison& c) {
  using S = Shown;
  Table t({{"variant", "variant"},
           {"controller", "controller"},
           {"kappa", "κ"},
           {"runs", "", S::kCsvOnly},
           {"failures", "", S::kCsvOnly},
           {"bound_runs", "bounds / ok runs"},
           {"J_over_optimal_min", "J/J* min"},
           {"J_over_optimal_median", "J/J* median"},
           {"J_over_optimal_mean", "J/J* mean"},
           {"J_over_optimal_max", "J/J* max"},
           {"", "bound status", S::kDisplayOnly},
           {"bound_solved", "", S::kCsvOnly},
           {"bound_not_solved", "", S::kCsvOnly},
           {"bound_max_iterations", "", S::kCsvOnly},
           {"bound_line_search_failed", "", S::kCsvOnly},
           {"bound_qp_failed", "", S::kCsvOnly},
           {"bound_above_J", "J* > J (runs)"}});
  for (const VariantSummary& s : c.summaries) {
    const OptimalGap& g = s.optimal;
    auto count = [&g](const char* status) {
      const auto n = g.statuses.find(status);
      return Integer(n == g.statuses.end() ? 0 : n->second);
    };
    // "9 solved, 1 max_iterations": the bounds of the ratio by status, solved first.
    std::string by_status;
    if (g.Solved() > 0) by_status = std::to_string(g.Solved()) + " solved";
    for (const auto& [status, n] : g.statuses) {
      if (status == "solved") continue;
      by_status += (by_status.empty() ? "" : ", ") + std::to_string(n) + " " + status;
    }
    const int ok_runs = s.runs - s.failures;
    t.Add({Text(s.variant), Word(s.controller), Word(KappaLabel(s.kappa)), Integer(s.runs),
           Integer(s.failures),
           Cell{std::to_string(g.bounds), std::to_string(g.bounds) + "/" + std::to_string(ok_runs)},
           Number(g.min, 4), Number(g.median, 4), Number(g.mean, 4), Number(g.max, 4),
           Cell{"", by_status.empty() ? "—" : by_status}, Integer(g.Solved()),
           Integer(g.NotSolved()), count("max_iterations"), count("line_search_failed"),
           count("qp_failed"), Integer(static_cast<std::int64_t>(g.above_run_ids.size()))});
  }
  return t;
}

Table PairTable(const ControllerComparison& c, const PairedDifference& p) {
  const auto& metrics = ComparedMetrics();
  auto median_of = [&c](const std::string& variant, double kappa, std::size_t m) {
    for (const VariantSummary& s : c.summaries) {
      if (s.variant == variant &&
          (s.kappa == kappa || (std::isnan(s.kappa) && std::isnan(kappa)))) {
        return s.metrics[m].median;
      }
    }
    return std::numeric_limits<double>::quiet_NaN();
  };
  const Shown d = Shown::kDisplayOnly;
  Table t({{"", "metric", d},
           {"", "unit", d},
           {"", p.reference + " median", d},
           {"", p.variant + " median", d},
           {"", "difference median [p05, p95]", d},
           {"", "reference better", d}});
  for (std::size_t m = 0; m < metrics.size(); ++m) {
    const MetricSpread& diff = p.difference[m];
    t.Add({Word(metrics[m].name), Word(metrics[m].unit),
           Number(median_of(p.reference, p.kappa, m), 4),
           Number(median_of(p.variant, p.kappa, m), 4),
           Word(Fixed(diff.median, 3) + " [" + Fixed(diff.p05, 3) + ", " + Fixed(diff.p95, 3) +
                "]"),
           Percent(p.reference_better[m], 3)});
  }
  if (!c.has_margins) return t;
  // The margins: each side's median [p05, p95] over its ok runs with margins ("—" for a
  // variant without them: AN-NDI has no frozen-time linear design), never a paired
  // difference (no compared controller has margins beside ARS-LQR's).
  const auto& margin_metrics = MarginMetrics();
  auto summary_of = [&c, &p](const std::string& variant) -> const VariantSummary* {
    for (const VariantSummary& s : c.summaries) {
      if (s.variant == variant &&
          (s.kappa == p.kappa || (std::isnan(s.kappa) && std::isnan(p.kappa)))) {
        return s.margin_runs > 0 ? &s : nullptr;
      }
    }
    return nullptr;
  };
  const VariantSummary* ref = summary_of(p.reference);
  const VariantSummary* var = summary_of(p.variant);
  auto spread = [](const VariantSummary* s, std::size_t m) {
    if (s == nullptr) return Cell{"", "—"};
    const MetricSpread& r = s->margins[m];
    return Word(Fixed(r.median, 4) + " [" + Fixed(r.p05, 4) + ", " + Fixed(r.p95, 4) + "]");
  };
  for (std::size_t m = 0; m < margin_metrics.size(); ++m) {
    t.Add({Word(margin_metrics[m].name), Word(margin_metrics[m].unit), spread(ref, m),
           spread(var, m), Cell{"", "—"}, Cell{"", "—"}});
  }
  return t;
}

Table TrueBesideBelievedTable(const std::vector<TrueBesideBelieved>& groups) {
  using S = Shown;
  Table t(KeyColumns(false, {{"runs", "runs"},
                          {"believed_max_cl_abscissa", "believed max abscissa (1/s)"},
                          {"true_max_cl_abscissa", "true max abscissa (1/s)"},
                          {"believed_min_certificate_margin", "believed min margin (1/s)"},
                          {"true_min_certificate_margin", "true min margin (1/s)"},
                          {"believed_held", "believed holds (runs)"},
                          {"believed_failed", "", S::kCsvOnly},
                          {"true_held", "true holds (runs)"},
                          {"true_failed", "", S::kCsvOnly},
                          {"true_worst_run", "least true margin: run (IC)"},
                          {"true_worst_ic", "", S::kCsvOnly}}));
  auto of_runs = [](int n, int runs) {
    return Cell{std::to_string(n), std::to_string(n) + "/" + std::to_string(runs)};
  };
  for (const TrueBesideBelieved& g : groups) {
    t.Add({Text(g.variant), Number(g.kappa, 4), Integer(g.steps), Integer(g.runs),
           Number(g.believed_max_abscissa, 4), Number(g.true_max_abscissa, 4),
           Number(g.believed_min_margin, 4), Number(g.true_min_margin, 4),
           of_runs(g.believed_held, g.runs), Integer(g.believed_failed),
           of_runs(g.true_held, g.runs), Integer(g.true_failed),
           g.true_worst_run < 0 ? Cell{"", "—"}
                                : Cell{std::to_string(g.true_worst_run),
                                       std::to_string(g.true_worst_run) + " (" +
                                           std::to_string(g.true_worst_ic) + ")"},
           g.true_worst_run < 0 ? Empty() : Integer(g.true_worst_ic)});
  }
  return t;
}

Table BelievedHoldsTrueFailsTable(const std::vector<TrueBesideBelieved>& groups) {
  Table t(KeyColumns(false, {{"runs", "runs"},
                          {"true_failed", "true fails (runs)"},
                          {"worst_run_id", "worst run"},
                          {"worst_ic_index", "its IC"},
                          {"worst_true_certificate_margin", "its true margin (1/s)"},
                          {"believed_min_certificate_margin", "believed min margin (1/s)"}}));
  for (const TrueBesideBelieved& g : groups) {
    if (!g.BelievedHoldsTrueFails()) continue;
    t.Add({Text(g.variant), Number(g.kappa, 4), Integer(g.steps), Integer(g.runs),
           Integer(g.true_failed), Integer(g.true_worst_run), Integer(g.true_worst_ic),
           Number(g.true_min_margin, 4), Number(g.believed_min_margin, 4)});
  }
  return t;
}

Table LtvGroupsTable(const LtvComparison& c) {
  using S = Shown;
  Table t(KeyColumns(false, {{"runs", "runs"},
                             {"ltv_computed", "", S::kCsvOnly},
                             {"ltv_certified", "LTV certified (runs)"},
                             {"certified_share", "LTV certified"},
                             {"frozen_held", "frozen holds (runs)"},
                             {"worst_rate_bound", "worst r (1/s)"},
                             {"worst_rate_run", "", S::kCsvOnly},
                             {"worst_rate_bound_constant", "its c"},
                             {"worst_window_growth", "worst window growth (run @ start s)"},
                             {"worst_window_run", "", S::kCsvOnly},
                             {"worst_window_t_s", "", S::kCsvOnly},
                             {"frozen_holds_ltv_fails", "frozen holds, LTV not"},
                             {"ltv_holds_frozen_fails", "LTV holds, frozen not"}}));
  auto of_runs = [](int n, int runs) {
    return Cell{std::to_string(n), std::to_string(n) + "/" + std::to_string(runs)};
  };
  for (const GroupLtv& g : c.groups) {
    const bool window = g.worst_window_run >= 0;
    t.Add({Text(g.variant), Number(g.kappa, 4), Integer(g.steps), Integer(g.runs),
           Integer(g.ltv_computed), of_runs(g.ltv_certified, g.runs), Percent(g.certified_share, 4),
           of_runs(g.frozen_held, g.runs), Number(g.worst_rate_bound, 4),
           g.worst_rate_run < 0 ? Empty() : Integer(g.worst_rate_run),
           Number(g.worst_rate_constant, 4),
           window ? Cell{FormatExact(g.worst_window_growth),
                         Fixed(g.worst_window_growth, 4) + " (run " +
                             std::to_string(g.worst_window_run) + " @ " +
                             Fixed(g.worst_window_t_s, 4) + ")"}
                  : Cell{FormatExact(g.worst_window_growth), "—"},
           window ? Integer(g.worst_window_run) : Empty(), Exact(g.worst_window_t_s),
           Integer(g.frozen_holds_ltv_fails), Integer(g.ltv_holds_frozen_fails)});
  }
  return t;
}

Table LtvDisagreementsTable(const LtvComparison& c, std::size_t max_rows) {
  Table t({{"disagreement", "verdicts"},
           {"run_id", "run"},
           {"variant", "variant"},
           {"kappa", "κ"},
           {"steps", "N"},
           {"ic_index", "IC"},
           {"status", "status"},
           {"min_certificate_margin", "believed margin (1/s)"},
           {"min_true_certificate_margin", "true margin (1/s)"},
           {"ltv_rate_bound", "r (1/s)"},
           {"ltv_bound_constant", "c"},
           {"ltv_max_window_growth", "worst window growth"},
           {"ltv_max_window_t_s", "its start (s)"},
           {"ltv_growth_exponent", "growth exponent (1/s)"}});
  for (std::size_t i = 0; i < c.disagreements.size() && i < max_rows; ++i) {
    const LtvDisagreement& d = c.disagreements[i];
    const RunRow& r = d.run;
    t.Add({d.frozen_holds ? Cell{"frozen_holds_ltv_fails", "frozen holds, LTV not"}
                          : Cell{"ltv_holds_frozen_fails", "LTV holds, frozen not"},
           Integer(r.run_id), Text(r.variant), Number(r.kappa, 4), Integer(r.steps),
           Integer(r.ic_index), Word(r.status), Number(r.min_certificate_margin, 4),
           Number(r.min_true_certificate_margin, 4), Number(r.ltv_rate_bound, 4),
           Number(r.ltv_bound_constant, 4), Number(r.ltv_max_window_growth, 4),
           Number(r.ltv_max_window_t_s, 4), Number(r.ltv_growth_exponent, 4)});
  }
  return t;
}

Table LtvWindowEnvelopeTable(const std::vector<GroupLtvWindowEnvelope>& envelopes) {
  Table t = Table::CsvOnly({"variant", "kappa", "steps", "t_s", "runs", "growing",
                            "log_growth_min", "log_growth_p05", "log_growth_median",
                            "log_growth_p95", "log_growth_max", "exact"});
  for (const GroupLtvWindowEnvelope& g : envelopes) {
    for (const LtvWindowEnvelopeRow& r : g.rows) {
      std::vector<Cell> row = {Text(g.variant), Number(g.kappa, 4), Integer(g.steps),
                               Exact(r.t_s), Integer(static_cast<std::int64_t>(r.log_growth.n)),
                               Integer(r.growing)};
      AddSpread(r.log_growth, &row);
      row.push_back(Integer(r.log_growth.exact ? 1 : 0));
      t.Add(std::move(row));
    }
  }
  return t;
}

Table LtvWindowEnvelopeSummaryTable(const std::vector<GroupLtvWindowEnvelope>& envelopes) {
  const Shown d = Shown::kDisplayOnly;
  Table t({{"", "variant", d},
           {"", "κ", d},
           {"", "N", d},
           {"", "runs (no window)", d},
           {"", "window starts (s)", d},
           {"", "median ln σ_max over time", d},
           {"", "largest median (t s)", d},
           {"", "largest p95 (t s)", d},
           {"", "largest max (t s)", d},
           {"", "least min (t s)", d},
           {"", "windows growing", d}});
  // The row of `g` where `of` is extreme (largest when `largest`), first in time on ties.
  const auto extreme = [](const GroupLtvWindowEnvelope& g, double Spread::*of, bool largest) {
    const LtvWindowEnvelopeRow* best = nullptr;
    for (const LtvWindowEnvelopeRow& r : g.rows) {
      const double v = r.log_growth.*of;
      if (std::isnan(v)) continue;
      if (best == nullptr || (largest ? v > best->log_growth.*of : v < best->log_growth.*of)) {
        best = &r;
      }
    }
    return best;
  };
  const auto at = [](const LtvWindowEnvelopeRow* r, double Spread::*of) {
    return r == nullptr ? Cell{"", "—"}
                        : Word(Fixed(r->log_growth.*of, 4) + " (" + Fixed(r->t_s, 5) + ")");
  };
  for (const GroupLtvWindowEnvelope& g : envelopes) {
    std::int64_t windows = 0, growing = 0;
    for (const LtvWindowEnvelopeRow& r : g.rows) {
      windows += static_cast<std::int64_t>(r.log_growth.n);
      growing += r.growing;
    }
    const LtvWindowEnvelopeRow* low_median = extreme(g, &Spread::median, false);
    const LtvWindowEnvelopeRow* high_median = extreme(g, &Spread::median, true);
    const std::string starts =
        g.rows.empty() ? "—"
                       : Fixed(g.rows.front().t_s, 5) + " … " + Fixed(g.rows.back().t_s, 5) +
                             " (" + std::to_string(g.rows.size()) + ")";
    t.Add({Text(g.variant), Number(g.kappa, 4), Integer(g.steps),
           Word(std::to_string(g.runs) + " (" + std::to_string(g.runs_no_window) + ")"),
           Word(starts),
           low_median == nullptr ? Cell{"", "—"}
                                 : Word(Fixed(low_median->log_growth.median, 4) + " … " +
                                        Fixed(high_median->log_growth.median, 4)),
           at(high_median, &Spread::median), at(extreme(g, &Spread::p95, true), &Spread::p95),
           at(extreme(g, &Spread::max, true), &Spread::max),
           at(extreme(g, &Spread::min, false), &Spread::min),
           windows == 0 ? Cell{"", "—"}
                        : Word(std::to_string(growing) + "/" + std::to_string(windows) + " (" +
                               Fixed(100.0 * static_cast<double>(growing) /
                                         static_cast<double>(windows), 3) +
                               " %)")});
  }
  return t;
}

Table DesignModelPenaltyTable(const DesignModelComparison& c) {
  Table t({{"variant", "variant"},
           {"exact_variant", "against"},
           {"design_model", "design model"},
           {"kappa", "κ"},
           {"pairs", "pairs both ok"},
           {"J_ratio_median", "J/J_exact median"},
           {"J_ratio_max", "J/J_exact max"},
           {"h_err_excess_median_m", "Δ max|h − h_ref| median (m)"},
           {"h_err_excess_max_m", "Δ max|h − h_ref| max (m)"},
           {"exact_ok_variant_failed", "exact ok, this failed"},
           {"variant_ok_exact_failed", "this ok, exact failed"},
           {"both_failed", "both failed"}});
  for (const DesignModelPenalty& p : c.rows) {
    t.Add({Text(p.variant), Text(p.exact_variant), Text(p.design_model), Number(p.kappa, 4),
           Integer(p.pairs), Number(p.cost_ratio_median, 4), Number(p.cost_ratio_max, 4),
           Number(p.h_err_excess_median_m, 4), Number(p.h_err_excess_max_m, 4),
           Integer(p.exact_ok_variant_failed), Integer(p.variant_ok_exact_failed),
           Integer(p.both_failed)});
  }
  return t;
}

Table MarginsTable(const std::vector<GroupMargins>& groups) {
  using S = Shown;
  Table t(KeyColumns(false, {{"designs", "designs"},
                          {"designs_failed", "", S::kCsvOnly},
                          {"min_pm_deg_e", "min PM δe (°)"},
                          {"min_pm_deg_t", "min PM δt (°)"},
                          {"min_delay_margin_s_e", "min delay margin δe (s)"},
                          {"min_delay_margin_s_t", "min delay margin δt (s)"},
                          {"min_disk_alpha", "min disk α"},
                          {"min_disk_alpha_gm_db", "its disk GM (dB)"},
                          {"min_disk_alpha_pm_deg", "its disk PM (°)"},
                          {"max_gm_low_db", "max lower GM (dB)"},
                          {"meets_6db_60deg", "", S::kCsvOnly},
                          {"share_6db_60deg", "6 dB / 60° (paper)"},
                          {"meets_6db_45deg", "", S::kCsvOnly},
                          {"share_6db_45deg", "6 dB / 45° (MIL-F-9490D)"},
                          {"delay_above_hold", "", S::kCsvOnly},
                          {"share_delay_above_hold", "delay margin > 0.05 s"},
                          {"worst_run_id", "worst design: run @ t (s)"},
                          {"worst_t_s", "", S::kCsvOnly},
                          {"worst_pm_deg", "its PM (°)"},
                          {"worst_delay_margin_s", "its delay margin (s)"}}));
  for (const GroupMargins& g : groups) {
    auto share = [&](int n) {
      return g.designs > 0 ? Percent(static_cast<double>(n) / g.designs, 3) : Cell{"", "—"};
    };
    const bool worst = g.worst_run >= 0;
    t.Add({Text(g.variant), Number(g.kappa, 4), Integer(g.steps), Integer(g.designs),
           Integer(g.designs_failed), Number(g.min_pm_deg_e, 4), Number(g.min_pm_deg_t, 4),
           Number(g.min_delay_margin_s_e, 4), Number(g.min_delay_margin_s_t, 4),
           Number(g.min_disk_alpha, 4), Number(g.its_disk_gm_db, 4),
           Number(g.its_disk_pm_deg, 4), Number(g.max_gm_low_db, 4), Integer(g.meets_paper),
           share(g.meets_paper), Integer(g.meets_mil), share(g.meets_mil),
           Integer(g.delay_above_hold), share(g.delay_above_hold),
           worst ? Cell{std::to_string(g.worst_run),
                        std::to_string(g.worst_run) + " @ " + Fixed(g.worst_t, 5)}
                 : Cell{"", "—"},
           worst ? Exact(g.worst_t) : Empty(), Number(g.worst_pm_deg, 4),
           Number(g.worst_delay_margin_s, 4)});
  }
  return t;
}

namespace {

// The margin envelopes' quantities: CSV prefix, display name, and the spread of a row.
struct MarginQuantity {
  const char* prefix;
  const char* heading;
  const Spread& (*of)(const MarginEnvelopeRow&);
};
const Spread& PmE(const MarginEnvelopeRow& r) { return r.pm_deg_e; }
const Spread& PmT(const MarginEnvelopeRow& r) { return r.pm_deg_t; }
const Spread& DelayE(const MarginEnvelopeRow& r) { return r.delay_margin_s_e; }
const Spread& DelayT(const MarginEnvelopeRow& r) { return r.delay_margin_s_t; }
const Spread& Alpha(const MarginEnvelopeRow& r) { return r.disk_alpha; }
constexpr MarginQuantity kMarginQuantities[] = {
    {"pm_deg_e", "PM δe (°)", PmE},
    {"pm_deg_t", "PM δt (°)", PmT},
    {"delay_margin_s_e", "delay margin δe (s)", DelayE},
    {"delay_margin_s_t", "delay margin δt (s)", DelayT},
    {"disk_alpha", "disk α", Alpha},
};

// The balanced disk margin α's exclusion region of the Nyquist plane (Seiler, Packard &
// Gahinet 2020, skew 0): L·f = −1 for a gain-phase f in the disk through (2 − α)/(2 + α) and
// (2 + α)/(2 − α) puts L in the disk through −(2 + α)/(2 − α) and −(2 − α)/(2 + α) on the
// real axis: centre −(4 + α²)/(4 − α²), radius 4α/(4 − α²). NaN for α ≥ 2 (a half-plane or
// more) and for a NaN α.
std::pair<double, double> DiskRegion(double alpha) {
  if (!(alpha >= 0.0 && alpha < 2.0)) {
    return {std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::quiet_NaN()};
  }
  const double d = 4.0 - alpha * alpha;
  return {-(4.0 + alpha * alpha) / d, 4.0 * alpha / d};
}

}  // namespace

Table MarginEnvelopesTable(const std::vector<GroupMarginEnvelope>& envelopes) {
  std::vector<std::string> names = {"variant", "kappa", "steps", "t"};
  for (const MarginQuantity& q : kMarginQuantities) {
    for (const char* stat : {"min", "p05", "median", "p95", "max"}) {
      names.push_back(std::string(q.prefix) + "_" + stat);
    }
  }
  for (const char* n : {"designs", "failed", "exact"}) names.push_back(n);
  Table t = Table::CsvOnly(names);
  for (const GroupMarginEnvelope& g : envelopes) {
    for (const MarginEnvelopeRow& r : g.rows) {
      std::vector<Cell> row = {Text(g.variant), Number(g.kappa, 4), Integer(g.steps),
                               Exact(r.t)};
      bool exact = true;
      for (const MarginQuantity& q : kMarginQuantities) {
        AddSpread(q.of(r), &row);
        exact = exact && q.of(r).exact;
      }
      row.push_back(Integer(r.designs));
      row.push_back(Integer(r.failed));
      row.push_back(Integer(exact ? 1 : 0));
      t.Add(std::move(row));
    }
  }
  return t;
}

Table MarginEnvelopeSummaryTable(const std::vector<GroupMarginEnvelope>& envelopes) {
  const Shown d = Shown::kDisplayOnly;
  std::vector<Column> columns = {{"", "variant", d}, {"", "κ", d}, {"", "N", d},
                                 {"", "frozen times", d}};
  for (const MarginQuantity& q : kMarginQuantities) {
    columns.push_back({"", std::string("least p05 ") + q.heading + " (t s)", d});
  }
  Table t(std::move(columns));
  for (const GroupMarginEnvelope& g : envelopes) {
    std::vector<Cell> row = {Text(g.variant), Number(g.kappa, 4), Integer(g.steps),
                             Integer(static_cast<std::int64_t>(g.rows.size()))};
    for (const MarginQuantity& q : kMarginQuantities) {
      const MarginEnvelopeRow* least = nullptr;
      for (const MarginEnvelopeRow& r : g.rows) {
        const double v = q.of(r).p05;
        if (!std::isnan(v) && (least == nullptr || v < q.of(*least).p05)) least = &r;
      }
      row.push_back(least == nullptr ? Cell{"", "—"}
                                     : Word(Fixed(q.of(*least).p05, 4) + " (" +
                                            Fixed(least->t, 5) + ")"));
    }
    t.Add(std::move(row));
  }
  return t;
}

Table WorstDesignsTable(const std::vector<WorstDesign>& designs) {
  using S = Shown;
  std::vector<Column> columns = KeyColumns(false, {{"run_id", "worst design: run @ t (s)"},
                                                   {"t_s", "", S::kCsvOnly},
                                                   {"drawn", "frequency response"},
                                                   {"reason", "", S::kCsvOnly}});
  // The stored margins: all in the CSV, the main ones displayed.
  const std::set<std::string> displayed = {"pm_deg_e", "wc_e", "delay_margin_s_e",
                                           "pm_deg_t", "wc_t", "disk_alpha"};
  const std::map<std::string, std::string> headings = {
      {"pm_deg_e", "PM δe (°)"},      {"wc_e", "ωc δe (rad/s)"},
      {"delay_margin_s_e", "delay margin δe (s)"}, {"pm_deg_t", "PM δt (°)"},
      {"wc_t", "ωc δt (rad/s)"},      {"disk_alpha", "disk α"}};
  LoopMargins probe;
  std::vector<std::string> margin_names;
  VisitRecordedMargins(probe, [&](const char* name, double) { margin_names.push_back(name); });
  for (const std::string& n : margin_names) {
    if (displayed.count(n)) {
      columns.push_back({n, headings.at(n)});
    } else {
      columns.push_back({n, "", S::kCsvOnly});
    }
  }
  for (const char* n : {"disk_w_e", "disk_w_t", "disk_w", "disk_center_e", "disk_radius_e",
                        "disk_center_t", "disk_radius_t", "disk_center", "disk_radius"}) {
    columns.push_back({n, "", S::kCsvOnly});
  }
  Table t(std::move(columns));
  for (const WorstDesign& w : designs) {
    std::vector<Cell> row = {Text(w.variant), Number(w.kappa, 4), Integer(w.steps),
                             Cell{std::to_string(w.run_id),
                                  std::to_string(w.run_id) + " @ " + Fixed(w.t, 5)},
                             Exact(w.t),
                             Cell{w.drawn ? "1" : "0",
                                  w.drawn ? "drawn" : "not drawn: " + w.reason},
                             Text(w.reason)};
    for (double v : w.stored) row.push_back(Number(v, 4));
    for (double v : w.disk_w) row.push_back(Exact(v));
    // Channel e, channel t, simultaneous (VisitRecordedMargins indices 10, 11, 12).
    for (int k : {10, 11, 12}) {
      const auto [centre, radius] = DiskRegion(w.stored[k]);
      row.push_back(Exact(centre));
      row.push_back(Exact(radius));
    }
    t.Add(std::move(row));
  }
  return t;
}

Table WorstDesignResponseTable(const std::vector<WorstDesign>& designs) {
  Table t = Table::CsvOnly({"variant", "kappa", "steps", "run_id", "t_s", "channel", "w_rad_s",
                            "re", "im", "mag_db", "phase_deg"});
  for (const WorstDesign& w : designs) {
    for (int ch = 0; ch < 2; ++ch) {
      for (const ResponsePoint& p : w.response) {
        const std::complex<double> l = p.channel[ch];
        t.Add({Text(w.variant), Exact(w.kappa), Integer(w.steps), Integer(w.run_id), Exact(w.t),
               Word(ch == 0 ? "e" : "t"), Exact(p.w_rad_s), Exact(l.real()), Exact(l.imag()),
               Exact(20.0 * std::log10(std::abs(l))),
               Exact(std::arg(l) * 180.0 / std::numbers::pi)});
      }
    }
  }
  return t;
}

Table WorstDesignLoopsTable(const std::vector<WorstDesign>& designs) {
  Table t = Table::CsvOnly({"variant", "kappa", "steps", "run_id", "t_s", "matrix", "row", "col",
                            "value"});
  for (const WorstDesign& w : designs) {
    if (!w.drawn) continue;
    const std::pair<const char*, const Eigen::MatrixXd*> matrices[] = {
        {"A", &w.A}, {"B", &w.B}, {"C", &w.C}, {"D", &w.D}};
    for (const auto& [name, m] : matrices) {
      for (Eigen::Index i = 0; i < m->rows(); ++i) {
        for (Eigen::Index j = 0; j < m->cols(); ++j) {
          t.Add({Text(w.variant), Exact(w.kappa), Integer(w.steps), Integer(w.run_id),
                 Exact(w.t), Word(name), Integer(i), Integer(j), Exact((*m)(i, j))});
        }
      }
    }
  }
  return t;
}

}  // namespace icestab::report
