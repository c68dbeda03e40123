// SPDX-License-Identifier: GPL-3.0-or-later
#pragma once
// The report's frozen time against time-varying (issue 15 item 4, docs/ltv.md, docs/report.md
// "Frozen time against time-varying"): per group (variant, κ, N) of ARS-LQR runs the share of
// runs the time-varying certificate proves (‖Φ(t, s)‖ ≤ c·e^{r(t − s)}, r < 0), the worst rate
// bound r and the worst window growth with its start time; and the runs whose verdicts
// disagree: every frozen-time certificate holds (believed and true loop) while the
// time-varying one does not, and the reverse. Computed from runs.csv rows only. Private to the
// report library; pure, thread-safe.

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "icestab/campaign/run_row.hpp"

namespace icestab::report {

/// Whether some run has the time-varying analysis (runs.csv ltv_certified not empty). False
/// for stores written before the columns and for stores with `analysis.ltv` off: the section
/// is then left out and the report is what it was before it.
bool HasLtv(const std::vector<RunRow>& runs);

/// A run's frozen-time verdict: every frozen-time certificate holds when
/// min_certificate_margin > 0 and min_true_certificate_margin > 0 (believed and true loop);
/// fails when either is ≤ 0; none when neither fails and one is NaN (no design was made).
enum class FrozenVerdict { kHolds, kFails, kNone };
FrozenVerdict FrozenVerdictOf(const RunRow& r);

/// One group (variant, κ, N) of ARS-LQR runs.
struct GroupLtv {
  std::string variant;
  double kappa = 0.0;
  int steps = 0;
  int runs = 0;
  int ltv_computed = 0;   ///< runs with the analysis (ltv_certified not empty)
  int ltv_certified = 0;  ///< runs with ltv_certified = "true"
  int frozen_held = 0;    ///< runs whose every frozen-time certificate holds
  /// ltv_certified / runs (a run without the analysis counts as not certified).
  double certified_share = 0.0;
  /// The largest ltv_rate_bound over the runs (NaN skipped; NaN when none), its run (the first
  /// in run order on ties; -1 when none) and that run's ltv_bound_constant c.
  double worst_rate_bound = 0.0;
  std::int64_t worst_rate_run = -1;
  double worst_rate_constant = 0.0;
  /// The largest ltv_max_window_growth over the runs, its run and its window's start time.
  double worst_window_growth = 0.0;
  std::int64_t worst_window_run = -1;
  double worst_window_t_s = 0.0;
  int frozen_holds_ltv_fails = 0;  ///< runs: frozen kHolds and ltv_certified = "false"
  int ltv_holds_frozen_fails = 0;  ///< runs: ltv_certified = "true" and frozen kFails
};

/// One run where the verdicts disagree.
struct LtvDisagreement {
  bool frozen_holds = false;  ///< true: frozen holds, time-varying fails; false: the reverse
  RunRow run;
};

struct LtvComparison {
  std::vector<GroupLtv> groups;  ///< in (variant, κ, N) order
  /// Frozen holds and time-varying fails first, then the reverse; each in run id order.
  std::vector<LtvDisagreement> disagreements;
};

/// `lqr_runs`: the ARS-LQR runs.
LtvComparison CompareLtv(const std::vector<RunRow>& lqr_runs);

/// `report.require_ltv_certificate` of the store's campaign.toml (LoadCampaign checked it when
/// the campaign ran); false when the file or the key is absent or the file is no longer TOML.
bool RequiresLtvCertificate(const std::filesystem::path& results);

}  // namespace icestab::report
