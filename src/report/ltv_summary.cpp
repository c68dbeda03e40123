// SPDX-License-Identifier: GPL-3.0-or-later
#include "ltv_summary.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <tuple>

#include "icestab/common/input_error.hpp"
#include "icestab/common/toml_reader.hpp"

namespace icestab::report {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// Folds `v` into the running maximum `*m` (NaN skipped; *m starts NaN); true when `v` is the
// new maximum (so the first run in run order wins ties).
bool FoldMax(double v, double* m) {
  if (std::isnan(v) || (!std::isnan(*m) && v <= *m)) return false;
  *m = v;
  return true;
}

}  // namespace

bool HasLtv(const std::vector<RunRow>& runs) {
  return std::any_of(runs.begin(), runs.end(),
                     [](const RunRow& r) { return !r.ltv_certified.empty(); });
}

FrozenVerdict FrozenVerdictOf(const RunRow& r) {
  const double b = r.min_certificate_margin, t = r.min_true_certificate_margin;
  if (b <= 0.0 || t <= 0.0) return FrozenVerdict::kFails;
  if (b > 0.0 && t > 0.0) return FrozenVerdict::kHolds;
  return FrozenVerdict::kNone;
}

LtvComparison CompareLtv(const std::vector<RunRow>& lqr_runs) {
  std::map<std::tuple<std::string, double, int>, std::vector<const RunRow*>> by_group;
  for (const RunRow& r : lqr_runs) by_group[{r.variant, r.kappa, r.steps}].push_back(&r);
  LtvComparison out;
  std::vector<LtvDisagreement> reverse;
  for (auto& [key, runs] : by_group) {
    std::sort(runs.begin(), runs.end(),
              [](const RunRow* a, const RunRow* b) { return a->run_id < b->run_id; });
    GroupLtv g;
    std::tie(g.variant, g.kappa, g.steps) = key;
    g.runs = static_cast<int>(runs.size());
    g.worst_rate_bound = g.worst_rate_constant = g.worst_window_growth = g.worst_window_t_s = kNaN;
    for (const RunRow* r : runs) {
      const FrozenVerdict frozen = FrozenVerdictOf(*r);
      if (frozen == FrozenVerdict::kHolds) ++g.frozen_held;
      if (r->ltv_certified.empty()) continue;
      ++g.ltv_computed;
      const bool certified = r->ltv_certified == "true";
      if (certified) ++g.ltv_certified;
      if (FoldMax(r->ltv_rate_bound, &g.worst_rate_bound)) {
        g.worst_rate_run = r->run_id;
        g.worst_rate_constant = r->ltv_bound_constant;
      }
      if (FoldMax(r->ltv_max_window_growth, &g.worst_window_growth)) {
        g.worst_window_run = r->run_id;
        g.worst_window_t_s = r->ltv_max_window_t_s;
      }
      if (frozen == FrozenVerdict::kHolds && !certified) {
        ++g.frozen_holds_ltv_fails;
        out.disagreements.push_back({true, *r});
      } else if (frozen == FrozenVerdict::kFails && certified) {
        ++g.ltv_holds_frozen_fails;
        reverse.push_back({false, *r});
      }
    }
    g.certified_share = static_cast<double>(g.ltv_certified) / g.runs;
    out.groups.push_back(g);
  }
  const auto by_id = [](const LtvDisagreement& a, const LtvDisagreement& b) {
    return a.run.run_id < b.run.run_id;
  };
  std::sort(out.disagreements.begin(), out.disagreements.end(), by_id);
  std::sort(reverse.begin(), reverse.end(), by_id);
  out.disagreements.insert(out.disagreements.end(), reverse.begin(), reverse.end());
  return out;
}

bool RequiresLtvCertificate(const std::filesystem::path& results) {
  const std::filesystem::path path = results / "campaign.toml";
  if (!std::filesystem::exists(path)) return false;
  try {
    TomlDocument doc(path);  // checked by LoadCampaign when the campaign ran
    return doc.Root().Table("report").Bool("require_ltv_certificate", false);
  } catch (const InputError&) {
    return false;  // not TOML any more (edited after the run): the report is still written
  }
}

}  // namespace icestab::report
