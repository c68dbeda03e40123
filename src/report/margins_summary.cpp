// SPDX-License-Identifier: GPL-3.0-or-later
#include "margins_summary.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <tuple>

#include "icestab/control/margins.hpp"

namespace icestab::report {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr int kMarginsOk = 1;  // MarginStatus::kOk as stored in frozen.bin

// Indices into FrozenEntry::margins, in VisitRecordedMargins order (control/margins.hpp).
static_assert(kNumRecordedMargins == 15, "the recorded margins changed: update these indices");
enum MarginIndex {
  kGmLowE = 0,
  kGmHighE = 1,
  kPmE = 2,
  kDelayE = 4,
  kGmLowT = 5,
  kGmHighT = 6,
  kPmT = 7,
  kDelayT = 9,
  kDiskAlpha = 12,
  kDiskGmDb = 13,
  kDiskPmDeg = 14,
};

// Folds v into the running minimum (maximum) `*m`, NaN skipped; true when v is the new one.
bool FoldMin(double v, double* m) {
  if (std::isnan(v) || !(std::isnan(*m) || v < *m)) return false;
  *m = v;
  return true;
}
void FoldMax(double v, double* m) {
  if (!std::isnan(v) && (std::isnan(*m) || v > *m)) *m = v;
}

// The lesser of both channels' values; NaN when either is NaN.
double Min2(double a, double b) { return std::isnan(a) || std::isnan(b) ? kNaN : std::min(a, b); }

// Both channels meet |GM| ≥ gm_db both ways and PM ≥ pm_deg (NaN meets nothing).
bool Meets(const std::array<double, kNumRecordedMargins>& m, double gm_db, double pm_deg) {
  return m[kGmLowE] <= -gm_db && m[kGmHighE] >= gm_db && m[kGmLowT] <= -gm_db &&
         m[kGmHighT] >= gm_db && m[kPmE] >= pm_deg && m[kPmT] >= pm_deg;
}

GroupMargins Fresh(const RunRow& r) {
  GroupMargins g;
  g.variant = r.variant;
  g.kappa = r.kappa;
  g.steps = r.steps;
  g.min_pm_deg_e = g.min_pm_deg_t = g.min_delay_margin_s_e = g.min_delay_margin_s_t = kNaN;
  g.min_disk_alpha = g.its_disk_gm_db = g.its_disk_pm_deg = g.max_gm_low_db = kNaN;
  g.worst_t = g.worst_pm_deg = g.worst_delay_margin_s = kNaN;
  return g;
}

void AddDesign(std::int64_t run_id, const FrozenEntry& e, GroupMargins* g) {
  const std::array<double, kNumRecordedMargins>& m = e.margins;
  ++g->designs;
  FoldMin(m[kPmE], &g->min_pm_deg_e);
  FoldMin(m[kPmT], &g->min_pm_deg_t);
  FoldMin(m[kDelayE], &g->min_delay_margin_s_e);
  FoldMin(m[kDelayT], &g->min_delay_margin_s_t);
  if (FoldMin(m[kDiskAlpha], &g->min_disk_alpha)) {
    g->its_disk_gm_db = m[kDiskGmDb];
    g->its_disk_pm_deg = m[kDiskPmDeg];
  }
  FoldMax(m[kGmLowE], &g->max_gm_low_db);
  FoldMax(m[kGmLowT], &g->max_gm_low_db);
  g->meets_paper += Meets(m, kPaperGainMarginDb, kPaperPhaseMarginDeg);
  g->meets_mil += Meets(m, kMilGainMarginDb, kMilPhaseMarginDeg);
  const double delay_s = Min2(m[kDelayE], m[kDelayT]);
  g->delay_above_hold += delay_s > kHoldDelayS;
  if (FoldMin(Min2(m[kPmE], m[kPmT]), &g->worst_pm_deg)) {
    g->worst_run = run_id;
    g->worst_t = e.t;
    g->worst_delay_margin_s = delay_s;
  }
}

}  // namespace

bool HasMargins(const ResultsReader& store, const std::vector<RunRow>& lqr_runs) {
  for (const RunRow& r : lqr_runs) {
    for (const FrozenEntry& e : store.Frozen(r.run_id)) {
      if (e.margins_status != 0) return true;
    }
  }
  return false;
}

std::vector<GroupMargins> SummarizeMargins(const ResultsReader& store,
                                           const std::vector<RunRow>& lqr_runs) {
  std::map<std::tuple<std::string, double, int>, GroupMargins> groups;
  for (const RunRow& r : lqr_runs) {
    auto [it, fresh] = groups.try_emplace({r.variant, r.kappa, r.steps});
    if (fresh) it->second = Fresh(r);
    const std::vector<FrozenEntry> frozen = store.Frozen(r.run_id);
    for (std::size_t i = 0; i < frozen.size(); ++i) {
      const FrozenEntry& e = frozen[i];
      // One design per frozen time: the later loops of a time repeat its margins.
      if (i > 0 && frozen[i - 1].t == e.t) continue;
      if (e.margins_status == kMarginsOk) {
        AddDesign(r.run_id, e, &it->second);
      } else if (e.margins_status != 0) {
        ++it->second.designs_failed;
      }
    }
  }
  std::vector<GroupMargins> out;
  for (auto& [key, g] : groups) out.push_back(std::move(g));
  return out;
}

}  // namespace icestab::report
