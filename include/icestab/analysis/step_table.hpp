// SPDX-License-Identifier: GPL-3.0-or-later
#pragma once
/// @file The relinearization-step table (paper Table 9 generalised, docs/report.md): for each
/// variant, κ and N, the cost J over initial conditions (mean, median, 95th percentile), J
/// normalized to N = 3 and to the best N paired by initial condition, the paper's Table 9
/// normalized to N = 3 beside it, the stable fraction, the worst certificate margin and
/// tracking error, redesigns and compute time per run; with margins recorded
/// (`analysis.margins`), the worst phase, delay and disk margins; with the time-varying analysis
/// (`analysis.ltv`, docs/ltv.md), the share of runs certified, the worst rate bound and the worst
/// window growth; with the optimal-cost bound (`analysis.optimal_bound`), J/J* (mean, max);
/// and the recommended N.

#include <map>
#include <optional>
#include <string>
#include <vector>

#include "icestab/campaign/results_store.hpp"

namespace icestab {

/// The paper's Table 9 costs (N → J), for N in {1, 2, 3, 5, 8, 10, 15, 20, 30, 40, 50, 70, 100}.
const std::map<int, double>& PaperTable9();

struct StepRow {
  std::string variant;
  double kappa = 0.0;
  int steps = 0;
  int runs = 0;
  double j_mean = 0, j_median = 0, j_p95 = 0;
  /// Mean over initial conditions of J(N, ic)/J(3, ic); NaN when N = 3 is not in the campaign.
  double j_over_n3 = 0.0;
  /// Mean over initial conditions of J(N, ic)/J(N*, ic), N* the N of least mean J.
  double j_over_best = 0.0;
  std::optional<double> paper_over_n3;  ///< Table 9's J(N)/J(3) when N is in the paper's list
  double stable_fraction = 0.0;  ///< runs `ok` with every frozen-time margin > 0
  double worst_margin = 0.0;
  double worst_h_err_m = 0.0;     ///< max over runs of max |h − h_ref|
  double worst_u_err_mps = 0.0;   ///< max over runs of max |u − u_ref|
  double mean_settling_s = 0.0;
  double redesigns_per_run = 0.0;
  double wall_ms_per_run = 0.0;  ///< from timings.csv; NaN when absent
  /// The worst margins over the runs (runs.csv `min_pm_deg`, `min_delay_margin_s`,
  /// `min_disk_alpha`: each run's worst over its designs and both channels, docs/margins.md),
  /// NaN skipped, over the runs that flew a design (status neither trim_failed nor bad_input,
  /// whose numbers are 0); NaN when no run has margins (margins off).
  double worst_pm_deg = 0.0;
  double worst_delay_margin_s = 0.0;
  double worst_disk_alpha = 0.0;
  /// The time-varying closed loop (runs.csv `ltv_certified`, `ltv_rate_bound` r,
  /// `ltv_max_window_growth`; docs/ltv.md): the share of the group's runs with ltv_certified =
  /// "true" (a run without the analysis counts as not certified), the largest r and the largest
  /// window growth over its runs, NaN skipped; all three NaN when no run of the group has it.
  double ltv_certified_fraction = 0.0;
  double worst_ltv_rate_bound = 0.0;
  double worst_ltv_window_growth = 0.0;
  /// The optimal-cost bound (runs.csv `optimal_cost_J`, `analysis.optimal_bound`,
  /// docs/controller.md): the mean and the largest over the group's runs of J/J*, runs without
  /// a finite positive J* skipped; NaN when no run of the group has one.
  double j_over_optimal_mean = 0.0;
  double j_over_optimal_max = 0.0;
};

struct StepRecommendation {
  std::string variant;
  double kappa = 0.0;
  int steps = 0;       ///< 0 when no N qualifies
  std::string reason;
};

struct StepTable {
  std::vector<StepRow> rows;
  std::vector<StepRecommendation> recommendations;
  /// Some run has the time-varying analysis (ltv_certified not empty).
  bool has_ltv = false;
  /// Some run has the optimal-cost bound (optimal_status not empty).
  bool has_optimal = false;
  /// The recommendation required every run of its N to be ltv-certified.
  bool require_ltv_certificate = false;
};

/// Builds the table. `tolerance`: a step qualifies when its paired mean J/J(best) ≤ 1 + tolerance
/// and all its runs are stable — and, with `require_ltv_certificate`
/// (`report.require_ltv_certificate`), all its runs are certified by the time-varying analysis
/// (ltv_certified = "true"); the recommendation is the largest qualifying N (the cheapest). When
/// no N qualifies, the recommendation's steps is 0 and its reason says why (with the
/// requirement: which N would qualify without it).
StepTable ComputeStepTable(const std::vector<RunRow>& runs,
                           const std::map<std::int64_t, double>& wall_s, double tolerance = 0.02,
                           bool require_ltv_certificate = false);

/// timings.csv of a store (run id → wall seconds); empty when absent.
std::map<std::int64_t, double> ReadTimings(const std::filesystem::path& dir);

}  // namespace icestab
