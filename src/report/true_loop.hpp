// SPDX-License-Identifier: GPL-3.0-or-later
#pragma once
// What the report says of a plant apart from the design model (issue 13, docs/plant.md,
// docs/report.md "True loop"): per group the believed certificate (the design model's
// frozen-time loop, what ARS-LQR certifies) beside the true one (the applied gain on the
// plant); the cost and tracking penalty of each design model against the exact design of the
// same scenario, runs paired; and the groups whose believed certificate holds while the true
// one fails. Computed from runs.csv rows and the manifest's variants; the envelopes and clouds
// of the true loop come from the analyses run on ResultsReader::TrueLoop(). Private to the
// report library; pure, thread-safe. (These are analyses; they live here because the issue's
// report work was scoped to src/report.)

#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "icestab/campaign/run_row.hpp"

namespace icestab::report {

/// Whether any ARS-LQR run's true loop differs from its believed one: max_true_cl_abscissa ≠
/// max_cl_abscissa or min_true_certificate_margin ≠ min_certificate_margin (NaN equals NaN).
/// False for every store whose plant is its design model (the new sections are then left out
/// and the report is what it was before them).
bool HasTrueLoop(const std::vector<RunRow>& runs);

/// One group (variant, κ, N) of ARS-LQR runs: the believed and the true certificate over its
/// runs (runs.csv). Maxima and minima skip NaN (a run that ended before its first design); a
/// run "holds" with margin > 0 and "fails" with margin ≤ 0, so a NaN margin does neither.
struct TrueBesideBelieved {
  std::string variant;
  double kappa = 0.0;
  int steps = 0;
  int runs = 0;
  double believed_max_abscissa = 0.0;  ///< max over runs of max_cl_abscissa (1/s)
  double true_max_abscissa = 0.0;      ///< max over runs of max_true_cl_abscissa (1/s)
  double believed_min_margin = 0.0;    ///< min over runs of min_certificate_margin (1/s)
  double true_min_margin = 0.0;        ///< min over runs of min_true_certificate_margin (1/s)
  int believed_held = 0, believed_failed = 0;
  int true_held = 0, true_failed = 0;
  std::int64_t true_worst_run = -1;  ///< the run of least true margin (-1: all NaN)
  int true_worst_ic = -1;            ///< its initial condition
  /// The believed certificate holds for every run and the true one fails for some.
  bool BelievedHoldsTrueFails() const { return believed_held == runs && true_failed > 0; }
};

/// One row per group of `lqr_runs` (ARS-LQR runs), in (variant, κ, N) order.
std::vector<TrueBesideBelieved> CompareTrueLoop(const std::vector<RunRow>& lqr_runs);

/// A design-model variant against the exact design of its scenario at one κ, runs paired by
/// (initial condition, κ, N).
struct DesignModelPenalty {
  std::string variant;
  std::string exact_variant;
  std::string design_model;  ///< e.g. "ice none", "ice estimated (κ̂ = 0.5κ, delay 0 s)"
  double kappa = 0.0;
  int pairs = 0;  ///< pairs with both runs ok (the statistics below are over these)
  double cost_ratio_median = 0.0;  ///< J / J_exact, nearest rank (NaN without pairs)
  double cost_ratio_max = 0.0;
  double h_err_excess_median_m = 0.0;  ///< max|h − h_ref| − the exact run's (m)
  double h_err_excess_max_m = 0.0;
  int exact_ok_variant_failed = 0;  ///< pairs where the exact run is ok and this one is not
  int variant_ok_exact_failed = 0;
  int both_failed = 0;
};

/// The design-model comparison of a store: the ARS-LQR variants that differ only in their
/// design model (a family: manifest entries equal but for name, first_run_id and design_model;
/// `[[controller.design_model]]` expands a scenario into such variants `<scenario>.<label>`),
/// each against the family's exact one.
struct DesignModelComparison {
  std::vector<DesignModelPenalty> rows;
  /// Families with no exact design model to compare against, each named by its scenario (the
  /// longest common prefix of its names before a '.', else the names joined by " / ").
  std::vector<std::string> stems_without_exact;
  bool applies() const { return !rows.empty() || !stems_without_exact.empty(); }
};

/// `variants`: the manifest's "variants" array (manifest.json, docs/results-format.md). The
/// exact variant of a family: design_model.ice = "exact", kappa_factor 1 and delay_s 0, aero
/// "nominal" preferred, else the first. Families of one variant, or whose
/// variants have one design model, are not compared. Rows in manifest order, then κ.
/// Throws nlohmann::json::exception when an entry lacks a name.
DesignModelComparison CompareDesignModels(const std::vector<RunRow>& runs,
                                          const nlohmann::json& variants);

}  // namespace icestab::report
