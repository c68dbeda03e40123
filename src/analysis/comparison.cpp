// SPDX-License-Identifier: GPL-3.0-or-later
#include "icestab/analysis/comparison.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <set>
#include <tuple>

namespace icestab {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

MetricSpread Spread(std::vector<double> v) {
  MetricSpread s{kNaN, kNaN, kNaN};
  if (v.empty()) return s;
  std::sort(v.begin(), v.end());
  // Nearest rank: the ⌈p·n⌉-th smallest.
  auto rank = [&](double p) {
    const auto k = static_cast<std::size_t>(std::ceil(p * static_cast<double>(v.size())));
    return v[std::clamp<std::size_t>(k, 1, v.size()) - 1];
  };
  s.p05 = rank(0.05);
  s.median = rank(0.5);
  s.p95 = rank(0.95);
  return s;
}

bool Ok(const RunRow& r) { return r.status == "ok"; }

// A bound J/J* can be taken of (the step table's rule): a finite J* > 0, and a finite J.
bool HasBound(const RunRow& r) {
  return std::isfinite(r.optimal_cost_J) && r.optimal_cost_J > 0.0 && std::isfinite(r.cost_J);
}

// J/J* over the ok runs of `group` with a bound; the runs with J* above J over all of them.
OptimalGap Gap(const std::vector<const RunRow*>& group) {
  OptimalGap g;
  std::vector<double> ratios;
  for (const RunRow* r : group) {
    if (BoundAboveRun(*r)) g.above_run_ids.push_back(r->run_id);
    if (!Ok(*r) || !HasBound(*r)) continue;
    ++g.bounds;
    ++g.statuses[r->optimal_status];
    ratios.push_back(r->cost_J / r->optimal_cost_J);
  }
  std::sort(g.above_run_ids.begin(), g.above_run_ids.end());
  if (ratios.empty()) {
    g.min = g.median = g.mean = g.max = kNaN;
    return g;
  }
  std::sort(ratios.begin(), ratios.end());
  g.min = ratios.front();
  g.max = ratios.back();
  g.median = Spread(ratios).median;
  double sum = 0.0;
  for (double x : ratios) sum += x;
  g.mean = sum / static_cast<double>(ratios.size());
  return g;
}

}  // namespace

int OptimalGap::Solved() const {
  const auto s = statuses.find("solved");
  return s == statuses.end() ? 0 : s->second;
}

bool BoundAboveRun(const RunRow& r) {
  return std::isfinite(r.optimal_cost_J) &&
         r.optimal_cost_J > r.cost_J * (1.0 + OptimalGap::kAboveRunTolerance);
}

std::vector<std::int64_t> RunsWithBoundAboveJ(const std::vector<RunRow>& runs) {
  std::vector<std::int64_t> ids;
  for (const RunRow& r : runs) {
    if (BoundAboveRun(r)) ids.push_back(r.run_id);
  }
  return ids;
}

const std::vector<ComparisonMetric>& ComparedMetrics() {
  static const std::vector<ComparisonMetric> k = {
      {"J", "–", [](const RunRow& r) { return r.cost_J; }},
      {"iae_h", "m·s", [](const RunRow& r) { return r.metrics.iae_h; }},
      {"iae_u", "m", [](const RunRow& r) { return r.metrics.iae_u; }},
      {"effort_e", "rad²/s", [](const RunRow& r) { return r.metrics.effort_e; }},
      {"effort_t", "1/s", [](const RunRow& r) { return r.metrics.effort_t; }},
      {"q_sign_changes", "–",
       [](const RunRow& r) { return static_cast<double>(r.metrics.q_sign_changes); }},
      {"tv_delta_e", "rad", [](const RunRow& r) { return r.metrics.tv_e; }},
      {"tv_delta_t", "–", [](const RunRow& r) { return r.metrics.tv_t; }},
      {"max_alpha_dev", "deg", [](const RunRow& r) { return r.metrics.max_alpha_dev_deg; }},
      {"max_h_err", "m", [](const RunRow& r) { return r.max_abs_h_err_m; }},
      {"max_u_err", "m/s", [](const RunRow& r) { return r.max_abs_u_err_mps; }},
  };
  return k;
}

const std::vector<ComparisonMetric>& MarginMetrics() {
  static const std::vector<ComparisonMetric> k = {
      {"min_pm_deg", "deg", [](const RunRow& r) { return r.min_pm_deg; }},
      {"min_delay_margin_s", "s", [](const RunRow& r) { return r.min_delay_margin_s; }},
      {"min_disk_alpha", "–", [](const RunRow& r) { return r.min_disk_alpha; }},
  };
  return k;
}

namespace {

// The closed-loop variants of a store in first-appearance (run id) order, with their
// controllers and first N, and their runs by (variant, κ, ic) at that N.
struct ComparedRuns {
  std::vector<std::string> variants;
  std::map<std::string, std::string> controller_of;
  std::map<std::string, int> first_steps;
  std::map<std::tuple<std::string, double, int>, const RunRow*> by_key;
  std::map<std::string, std::set<double>> kappas;

  explicit ComparedRuns(const std::vector<RunRow>& runs) {
    for (const RunRow& r : runs) {
      if (r.controller == "open_loop") continue;
      if (controller_of.emplace(r.variant, r.controller).second) {
        variants.push_back(r.variant);
        first_steps[r.variant] = r.steps;
      }
    }
    for (const RunRow& r : runs) {
      if (r.controller == "open_loop" || r.steps != first_steps[r.variant]) continue;
      by_key[{r.variant, r.kappa, r.ic_index}] = &r;
      kappas[r.variant].insert(r.kappa);
    }
  }

  // The variant's κ values, then NaN (all κ together) when there are several.
  std::vector<double> KappaGroups(const std::string& v) const {
    const std::set<double>& k = kappas.at(v);
    std::vector<double> ks(k.begin(), k.end());
    if (ks.size() > 1) ks.push_back(kNaN);
    return ks;
  }

  static bool InGroup(const std::tuple<std::string, double, int>& key, const std::string& v,
                      double k) {
    return std::get<0>(key) == v && (std::isnan(k) || std::get<1>(key) == k);
  }
};

// The reference of a variant: the nearest ARS-LQR variant before it in the file, else the
// first ARS-LQR variant, else (no ARS-LQR at all) the first variant. ARS-LQR variants are
// references only.
std::map<std::string, std::string> References(const ComparedRuns& c) {
  std::map<std::string, std::string> reference_of;
  std::string first_lqr;
  for (const std::string& v : c.variants) {
    if (c.controller_of.at(v) == "ars_lqr" && first_lqr.empty()) first_lqr = v;
  }
  std::string last_lqr;
  for (const std::string& v : c.variants) {
    if (c.controller_of.at(v) == "ars_lqr") {
      last_lqr = v;
    } else if (!first_lqr.empty()) {
      reference_of[v] = last_lqr.empty() ? first_lqr : last_lqr;
    } else if (v != c.variants.front()) {
      reference_of[v] = c.variants.front();
    }
  }
  return reference_of;
}

// Each metric's spread over the ok runs of variant v at κ (NaN: all κ), and the failures;
// with `margins`, each margin's spread over the ok runs that have margins; with `optimal`,
// J/J*.
VariantSummary Summarize(const ComparedRuns& c, const std::string& v, double k, bool margins,
                         bool optimal) {
  const auto& metrics = ComparedMetrics();
  const auto& margin_metrics = MarginMetrics();
  VariantSummary s;
  s.variant = v;
  s.controller = c.controller_of.at(v);
  s.kappa = k;
  std::vector<std::vector<double>> values(metrics.size()), margin_values(margin_metrics.size());
  std::vector<const RunRow*> group;
  for (const auto& [key, r] : c.by_key) {
    if (!ComparedRuns::InGroup(key, v, k)) continue;
    group.push_back(r);
    ++s.runs;
    if (!Ok(*r)) {
      ++s.failures;
      continue;
    }
    for (std::size_t m = 0; m < metrics.size(); ++m) values[m].push_back(metrics[m].get(*r));
    if (!margins || std::isnan(r->min_pm_deg)) continue;
    ++s.margin_runs;
    for (std::size_t m = 0; m < margin_metrics.size(); ++m) {
      const double x = margin_metrics[m].get(*r);
      if (!std::isnan(x)) margin_values[m].push_back(x);
    }
  }
  for (auto& vals : values) s.metrics.push_back(Spread(std::move(vals)));
  if (margins) {
    for (auto& vals : margin_values) s.margins.push_back(Spread(std::move(vals)));
  }
  if (optimal) s.optimal = Gap(group);
  return s;
}

// Variant minus reference, run by run on the same (κ, initial condition), where both are ok;
// the failures counted by side.
PairedDifference Pair(const ComparedRuns& c, const std::string& v, const std::string& reference,
                      double k) {
  const auto& metrics = ComparedMetrics();
  PairedDifference p;
  p.variant = v;
  p.reference = reference;
  p.kappa = k;
  std::vector<std::vector<double>> diffs(metrics.size());
  std::vector<int> better(metrics.size(), 0);
  for (const auto& [key, r] : c.by_key) {
    if (!ComparedRuns::InGroup(key, v, k)) continue;
    const auto ref = c.by_key.find({reference, std::get<1>(key), std::get<2>(key)});
    if (ref == c.by_key.end()) continue;
    const bool a = Ok(*ref->second), b = Ok(*r);
    if (!a && !b) ++p.both_failed;
    if (!a && b) ++p.reference_only_failed;
    if (a && !b) ++p.variant_only_failed;
    if (!a || !b) continue;
    ++p.pairs;
    for (std::size_t m = 0; m < metrics.size(); ++m) {
      const double x = metrics[m].get(*r), y = metrics[m].get(*ref->second);
      diffs[m].push_back(x - y);
      if (y < x) ++better[m];
    }
  }
  for (std::size_t m = 0; m < metrics.size(); ++m) {
    p.difference.push_back(Spread(std::move(diffs[m])));
    p.reference_better.push_back(p.pairs > 0 ? static_cast<double>(better[m]) / p.pairs
                                             : kNaN);
  }
  return p;
}

}  // namespace

ControllerComparison CompareControllers(const std::vector<RunRow>& runs) {
  ControllerComparison out;
  const ComparedRuns c(runs);
  if (c.variants.size() < 2) return out;
  const std::map<std::string, std::string> reference_of = References(c);
  if (reference_of.empty()) return out;
  out.reference = reference_of.begin()->second;
  for (const auto& [v, ref] : reference_of) {
    if (ref != out.reference) out.reference = "per variant";
  }
  // Ok runs only: a trim_failed or bad_input row leaves its numbers at 0, not NaN.
  for (const auto& [key, r] : c.by_key) out.has_margins |= Ok(*r) && !std::isnan(r->min_pm_deg);
  for (const auto& [key, r] : c.by_key) out.has_optimal |= !r->optimal_status.empty();
  for (const std::string& v : c.variants) {
    for (double k : c.KappaGroups(v)) {
      out.summaries.push_back(Summarize(c, v, k, out.has_margins, out.has_optimal));
    }
  }
  for (const std::string& v : c.variants) {
    const auto ref = reference_of.find(v);
    if (ref == reference_of.end()) continue;
    for (double k : c.KappaGroups(v)) out.pairs.push_back(Pair(c, v, ref->second, k));
  }
  return out;
}

}  // namespace icestab
