// SPDX-License-Identifier: GPL-3.0-or-later
#include "true_loop.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <tuple>

#include "icestab/common/text.hpp"

namespace icestab::report {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

bool SameValue(double a, double b) { return a == b || (std::isnan(a) && std::isnan(b)); }

// Folds v into the running maximum (or minimum) `*m`, NaN skipped; *m starts NaN.
void FoldMax(double v, double* m) {
  if (!std::isnan(v) && (std::isnan(*m) || v > *m)) *m = v;
}
void FoldMin(double v, double* m) {
  if (!std::isnan(v) && (std::isnan(*m) || v < *m)) *m = v;
}

// The nearest-rank median (the ⌈n/2⌉-th smallest) and the max; NaN when empty.
std::pair<double, double> MedianAndMax(std::vector<double> v) {
  if (v.empty()) return {kNaN, kNaN};
  const auto mid = v.begin() + static_cast<std::ptrdiff_t>((v.size() + 1) / 2 - 1);
  std::nth_element(v.begin(), mid, v.end());
  return {*mid, *std::max_element(v.begin(), v.end())};
}

// One manifest variant as the design-model comparison sees it.
struct VariantDesign {
  std::string name;
  std::string family;  ///< the entry without name, first_run_id and design_model, as text
  nlohmann::json design_model;
};

VariantDesign ReadVariantDesign(const nlohmann::json& entry) {
  VariantDesign v;
  v.name = entry.at("name").get<std::string>();
  v.design_model = entry.value("design_model", nlohmann::json::object());
  nlohmann::json rest = entry;
  for (const char* k : {"name", "first_run_id", "design_model"}) rest.erase(k);
  v.family = rest.dump();
  return v;
}

// A family's name: the scenario its variants were expanded from, `<scenario>.<label>` — the
// longest common prefix of the names that ends before a '.' (labels may hold dots too:
// "kappa_0.5"), else the names joined by " / ".
std::string FamilyStem(const std::vector<const VariantDesign*>& members) {
  std::string prefix = members.front()->name;
  for (const VariantDesign* v : members) {
    const auto end = std::mismatch(prefix.begin(), prefix.end(), v->name.begin(), v->name.end());
    prefix.erase(end.first, prefix.end());
  }
  const std::size_t dot = prefix.rfind('.');
  if (dot != std::string::npos && dot > 0) return prefix.substr(0, dot);
  std::string names;
  for (const VariantDesign* v : members) names += (names.empty() ? "" : " / ") + v->name;
  return names;
}

bool IsExact(const nlohmann::json& dm) {
  return dm.value("ice", "") == "exact" && dm.value("kappa_factor", 1.0) == 1.0 &&
         dm.value("delay_s", 0.0) == 0.0;
}

// "ice none", "ice estimated (κ̂ = 0.5κ, delay 10 s)", with ", aero plant" when it knows the
// plant's dispersions.
std::string DesignModelLabel(const nlohmann::json& dm) {
  std::string s = "ice " + dm.value("ice", std::string("?"));
  if (dm.value("ice", "") == "estimated") {
    s += " (κ̂ = " + FormatExact(dm.value("kappa_factor", 1.0)) + "κ, delay " +
         FormatExact(dm.value("delay_s", 0.0)) + " s)";
  }
  if (dm.value("aero", "nominal") != "nominal") s += ", aero " + dm.value("aero", std::string());
  return s;
}

// The exact variant of a family (index into `members`), or -1.
int ExactMember(const std::vector<const VariantDesign*>& members) {
  int exact = -1;
  for (std::size_t i = 0; i < members.size(); ++i) {
    const nlohmann::json& dm = members[i]->design_model;
    if (!IsExact(dm)) continue;
    if (exact < 0) exact = static_cast<int>(i);
    if (dm.value("aero", "nominal") == "nominal") return static_cast<int>(i);
  }
  return exact;
}

using PairKey = std::tuple<int, double, int>;  // (ic_index, κ, N)

// The penalty rows of one variant against the exact runs, one per κ.
std::vector<DesignModelPenalty> PenaltyRows(const VariantDesign& v, const VariantDesign& exact,
                                            const std::vector<const RunRow*>& runs,
                                            const std::map<PairKey, const RunRow*>& exact_runs) {
  struct Acc {
    DesignModelPenalty row;
    std::vector<double> ratios, excess;
  };
  std::map<double, Acc> by_kappa;
  for (const RunRow* r : runs) {
    const auto it = exact_runs.find({r->ic_index, r->kappa, r->steps});
    if (it == exact_runs.end()) continue;  // partial store: its partner has not run yet
    Acc& a = by_kappa[r->kappa];
    const bool ok = r->status == "ok", exact_ok = it->second->status == "ok";
    if (ok && exact_ok) {
      ++a.row.pairs;
      a.ratios.push_back(r->cost_J / it->second->cost_J);
      a.excess.push_back(r->max_abs_h_err_m - it->second->max_abs_h_err_m);
    } else if (exact_ok) {
      ++a.row.exact_ok_variant_failed;
    } else if (ok) {
      ++a.row.variant_ok_exact_failed;
    } else {
      ++a.row.both_failed;
    }
  }
  std::vector<DesignModelPenalty> out;
  for (auto& [kappa, a] : by_kappa) {
    a.row.variant = v.name;
    a.row.exact_variant = exact.name;
    a.row.design_model = DesignModelLabel(v.design_model);
    a.row.kappa = kappa;
    std::tie(a.row.cost_ratio_median, a.row.cost_ratio_max) = MedianAndMax(a.ratios);
    std::tie(a.row.h_err_excess_median_m, a.row.h_err_excess_max_m) = MedianAndMax(a.excess);
    out.push_back(a.row);
  }
  return out;
}

}  // namespace

bool HasTrueLoop(const std::vector<RunRow>& runs) {
  return std::any_of(runs.begin(), runs.end(), [](const RunRow& r) {
    return r.controller == "ars_lqr" &&
           !(SameValue(r.max_true_cl_abscissa, r.max_cl_abscissa) &&
             SameValue(r.min_true_certificate_margin, r.min_certificate_margin));
  });
}

std::vector<TrueBesideBelieved> CompareTrueLoop(const std::vector<RunRow>& lqr_runs) {
  std::map<std::tuple<std::string, double, int>, TrueBesideBelieved> groups;
  for (const RunRow& r : lqr_runs) {
    auto [it, fresh] = groups.try_emplace({r.variant, r.kappa, r.steps});
    TrueBesideBelieved& g = it->second;
    if (fresh) {
      g.variant = r.variant;
      g.kappa = r.kappa;
      g.steps = r.steps;
      g.believed_max_abscissa = g.true_max_abscissa = kNaN;
      g.believed_min_margin = g.true_min_margin = kNaN;
    }
    ++g.runs;
    FoldMax(r.max_cl_abscissa, &g.believed_max_abscissa);
    FoldMax(r.max_true_cl_abscissa, &g.true_max_abscissa);
    FoldMin(r.min_certificate_margin, &g.believed_min_margin);
    const double before = g.true_min_margin;
    FoldMin(r.min_true_certificate_margin, &g.true_min_margin);
    if (!SameValue(before, g.true_min_margin)) {  // a new least true margin: the worst run
      g.true_worst_run = r.run_id;
      g.true_worst_ic = r.ic_index;
    }
    g.believed_held += r.min_certificate_margin > 0.0;
    g.believed_failed += r.min_certificate_margin <= 0.0;
    g.true_held += r.min_true_certificate_margin > 0.0;
    g.true_failed += r.min_true_certificate_margin <= 0.0;
  }
  std::vector<TrueBesideBelieved> out;
  for (auto& [key, g] : groups) out.push_back(std::move(g));
  return out;
}

DesignModelComparison CompareDesignModels(const std::vector<RunRow>& runs,
                                          const nlohmann::json& variants) {
  std::vector<VariantDesign> designs;
  for (const nlohmann::json& e : variants) {
    if (e.value("controller", "") == "ars_lqr") designs.push_back(ReadVariantDesign(e));
  }
  // Families in manifest order; only those of two or more variants with different designs.
  std::vector<std::string> family_order;
  std::map<std::string, std::vector<const VariantDesign*>> families;
  for (const VariantDesign& v : designs) {
    auto& members = families[v.family];
    if (members.empty()) family_order.push_back(v.family);
    members.push_back(&v);
  }
  std::map<std::string, std::vector<const RunRow*>> runs_of;
  for (const RunRow& r : runs) runs_of[r.variant].push_back(&r);
  DesignModelComparison c;
  for (const std::string& f : family_order) {
    const std::vector<const VariantDesign*>& members = families[f];
    const bool differ = std::any_of(members.begin(), members.end(), [&](const VariantDesign* v) {
      return v->design_model != members.front()->design_model;
    });
    if (!differ) continue;
    const int exact = ExactMember(members);
    if (exact < 0) {
      c.stems_without_exact.push_back(FamilyStem(members));
      continue;
    }
    std::map<PairKey, const RunRow*> exact_runs;
    for (const RunRow* r : runs_of[members[exact]->name]) {
      exact_runs[{r->ic_index, r->kappa, r->steps}] = r;
    }
    for (std::size_t i = 0; i < members.size(); ++i) {
      if (static_cast<int>(i) == exact) continue;
      for (DesignModelPenalty& p :
           PenaltyRows(*members[i], *members[exact], runs_of[members[i]->name], exact_runs)) {
        c.rows.push_back(std::move(p));
      }
    }
  }
  return c;
}

}  // namespace icestab::report
