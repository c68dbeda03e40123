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

}  // namespace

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

ControllerComparison CompareControllers(const std::vector<RunRow>& runs) {
  ControllerComparison out;
  const auto& metrics = ComparedMetrics();
  // Closed-loop variants in first-appearance (run id) order.
  std::vector<std::string> variants;
  std::map<std::string, std::string> controller_of;
  std::map<std::string, int> first_steps;
  for (const RunRow& r : runs) {
    if (r.controller == "open_loop") continue;
    if (controller_of.emplace(r.variant, r.controller).second) {
      variants.push_back(r.variant);
      first_steps[r.variant] = r.steps;
    }
  }
  if (variants.size() < 2) return out;
  // The reference of a variant: the nearest ARS-LQR variant before it in the file, else the
  // first ARS-LQR variant, else (no ARS-LQR at all) the first variant. ARS-LQR variants are
  // references only.
  std::map<std::string, std::string> reference_of;
  std::string first_lqr;
  for (const std::string& v : variants) {
    if (controller_of[v] == "ars_lqr" && first_lqr.empty()) first_lqr = v;
  }
  {
    std::string last_lqr;
    for (const std::string& v : variants) {
      if (controller_of[v] == "ars_lqr") {
        last_lqr = v;
      } else if (!first_lqr.empty()) {
        reference_of[v] = last_lqr.empty() ? first_lqr : last_lqr;
      } else if (v != variants.front()) {
        reference_of[v] = variants.front();
      }
    }
  }
  if (reference_of.empty()) return out;
  out.reference = reference_of.begin()->second;
  for (const auto& [v, ref] : reference_of) {
    if (ref != out.reference) out.reference = "per variant";
  }
  // Runs by (variant, κ, ic) at the variant's first N.
  std::map<std::tuple<std::string, double, int>, const RunRow*> by_key;
  std::map<std::string, std::set<double>> kappas;
  for (const RunRow& r : runs) {
    if (r.controller == "open_loop" || r.steps != first_steps[r.variant]) continue;
    by_key[{r.variant, r.kappa, r.ic_index}] = &r;
    kappas[r.variant].insert(r.kappa);
  }
  for (const std::string& v : variants) {
    std::vector<double> ks(kappas[v].begin(), kappas[v].end());
    if (ks.size() > 1) ks.push_back(kNaN);
    for (double k : ks) {
      VariantSummary s;
      s.variant = v;
      s.controller = controller_of[v];
      s.kappa = k;
      std::vector<std::vector<double>> values(metrics.size());
      for (const auto& [key, r] : by_key) {
        if (std::get<0>(key) != v || (!std::isnan(k) && std::get<1>(key) != k)) continue;
        ++s.runs;
        if (!Ok(*r)) {
          ++s.failures;
          continue;
        }
        for (std::size_t m = 0; m < metrics.size(); ++m) values[m].push_back(metrics[m].get(*r));
      }
      for (auto& vals : values) s.metrics.push_back(Spread(std::move(vals)));
      out.summaries.push_back(std::move(s));
    }
  }
  for (const std::string& v : variants) {
    const auto has_ref = reference_of.find(v);
    if (has_ref == reference_of.end()) continue;
    const std::string& reference = has_ref->second;
    std::vector<double> ks(kappas[v].begin(), kappas[v].end());
    if (ks.size() > 1) ks.push_back(kNaN);
    for (double k : ks) {
      PairedDifference p;
      p.variant = v;
      p.reference = reference;
      p.kappa = k;
      std::vector<std::vector<double>> diffs(metrics.size());
      std::vector<int> better(metrics.size(), 0);
      for (const auto& [key, r] : by_key) {
        if (std::get<0>(key) != v || (!std::isnan(k) && std::get<1>(key) != k)) continue;
        const auto ref = by_key.find({reference, std::get<1>(key), std::get<2>(key)});
        if (ref == by_key.end()) continue;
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
      out.pairs.push_back(std::move(p));
    }
  }
  return out;
}

}  // namespace icestab
