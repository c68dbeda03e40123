// SPDX-License-Identifier: GPL-3.0-or-later
#pragma once
/// @file The controller comparison of a results store (docs/report.md, "Controller
/// comparison"): per variant and κ the comparison metrics over initial conditions, and per
/// non-ARS-LQR variant the paired differences against its reference — the nearest ARS-LQR
/// variant before it in the campaign file (so a file can hold several flights, each an
/// ARS-LQR variant followed by the variants compared with it) — runs paired by initial
/// condition and κ.

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "icestab/campaign/results_store.hpp"

namespace icestab {

/// The metrics compared, in display order: name, unit, and how to read it from a row.
struct ComparisonMetric {
  const char* name;
  const char* unit;
  double (*get)(const RunRow&);
};
const std::vector<ComparisonMetric>& ComparedMetrics();

/// The robustness margins shown beside them when the store has margins (`analysis.margins`,
/// docs/margins.md): each run's worst phase margin, delay margin and simultaneous disk α
/// (runs.csv `min_pm_deg`, `min_delay_margin_s`, `min_disk_alpha`). ARS-LQR only: AN-NDI has
/// no frozen-time linear design, so they are summarized per variant and never paired.
const std::vector<ComparisonMetric>& MarginMetrics();

/// Nearest-rank quantiles of the ok runs of a variant at one κ (κ NaN: all κ together).
struct MetricSpread {
  double p05 = 0.0, median = 0.0, p95 = 0.0;
};

/// J/J* of a variant at one κ: each run's cost J over its optimal-cost bound J* (runs.csv
/// `optimal_cost_J`, `optimal_status`; `analysis.optimal_bound`, docs/controller.md,
/// "Optimal-cost bound") — how far the controller is from the best trajectory found for the
/// same plant, ice and gusts, known exactly.
struct OptimalGap {
  /// A run whose J* exceeds J·(1 + kAboveRunTolerance) is a bug (issue 16: J* bounds every
  /// controller's J from below). The tolerance is J's rounding: an AN-NDI run's J* may equal
  /// its J recomputed.
  static constexpr double kAboveRunTolerance = 1e-12;
  int bounds = 0;  ///< ok runs with a bound (a finite J* > 0): the ratio's runs
  /// Those runs per optimal_status: `solved` (a KKT point to 1e-6); `max_iterations`,
  /// `line_search_failed`, `qp_failed` stopped at a feasible trajectory short of a KKT point,
  /// whose J* lies above the optimum and so understates J/J*.
  std::map<std::string, int> statuses;
  /// Every run of the group (ok or not) with a finite J* above J·(1 + kAboveRunTolerance),
  /// in run id order.
  std::vector<std::int64_t> above_run_ids;
  /// J/J* over the `bounds` runs: min, nearest-rank median, mean, max; NaN without bounds.
  double min = 0.0, median = 0.0, mean = 0.0, max = 0.0;
  int Solved() const;
  int NotSolved() const { return bounds - Solved(); }
};

struct VariantSummary {
  std::string variant;
  std::string controller;
  double kappa = 0.0;  ///< NaN: all κ
  int runs = 0;
  int failures = 0;  ///< status other than ok
  std::vector<MetricSpread> metrics;  ///< one per ComparedMetrics(), over the ok runs
  /// One per MarginMetrics(), over the ok runs with margins (NaN skipped); empty unless
  /// ControllerComparison::has_margins.
  std::vector<MetricSpread> margins;
  int margin_runs = 0;  ///< ok runs with margins (a finite or infinite min_pm_deg)
  OptimalGap optimal;   ///< zero counts unless ControllerComparison::has_optimal
};

/// Paired differences (variant − reference) over the pairs where both runs are ok.
struct PairedDifference {
  std::string variant;
  std::string reference;
  double kappa = 0.0;  ///< NaN: all κ
  int pairs = 0;              ///< pairs with both runs ok
  int reference_only_failed = 0;
  int variant_only_failed = 0;
  int both_failed = 0;
  std::vector<MetricSpread> difference;      ///< one per metric
  std::vector<double> reference_better;      ///< fraction of pairs with reference < variant
};

struct ControllerComparison {
  /// The reference variant; "per variant" when they differ; empty when nothing is compared.
  std::string reference;
  std::vector<VariantSummary> summaries;
  std::vector<PairedDifference> pairs;
  /// Some compared run has margins (a non-NaN min_pm_deg): the summaries carry `margins`.
  bool has_margins = false;
  /// Some compared run has an optimal-cost bound (a non-empty optimal_status): the summaries
  /// carry `optimal`.
  bool has_optimal = false;
  bool applies() const { return !pairs.empty(); }
};

/// Whether J* lies above the run's J: a finite optimal_cost_J > cost_J·(1 + tolerance).
bool BoundAboveRun(const RunRow& r);
/// Every run of `runs` (any controller, N and status) whose bound lies above its J, in the
/// order of `runs`: a bug, which the report names (docs/report.md).
std::vector<std::int64_t> RunsWithBoundAboveJ(const std::vector<RunRow>& runs);

/// Pairs every non-ARS-LQR closed-loop variant with its reference on (initial condition, κ);
/// where a variant has several N, its runs at its first N are used.
ControllerComparison CompareControllers(const std::vector<RunRow>& runs);

}  // namespace icestab
