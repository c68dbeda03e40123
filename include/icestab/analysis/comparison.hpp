// SPDX-License-Identifier: GPL-3.0-or-later
#pragma once
/// @file The controller comparison of a results store (docs/report.md, "Controller
/// comparison"): per variant and κ the comparison metrics over initial conditions, and per
/// non-ARS-LQR variant the paired differences against its reference — the nearest ARS-LQR
/// variant before it in the campaign file (so a file can hold several flights, each an
/// ARS-LQR variant followed by the variants compared with it) — runs paired by initial
/// condition and κ.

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
  bool applies() const { return !pairs.empty(); }
};

/// Pairs every non-ARS-LQR closed-loop variant with its reference on (initial condition, κ);
/// where a variant has several N, its runs at its first N are used.
ControllerComparison CompareControllers(const std::vector<RunRow>& runs);

}  // namespace icestab
