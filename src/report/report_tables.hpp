// SPDX-License-Identifier: GPL-3.0-or-later
#pragma once
// The report's tables as table models (table.hpp), each built once from the analyses and
// rendered to CSV and, where it is displayed, to Markdown and HTML (docs/report.md lists the
// columns). Private to the report library; pure.

#include <cstdint>
#include <filesystem>
#include <vector>

#include "icestab/analysis/clouds.hpp"
#include "icestab/analysis/comparison.hpp"
#include "icestab/analysis/envelope.hpp"
#include "icestab/analysis/margin_envelope.hpp"
#include "icestab/analysis/step_table.hpp"
#include "ltv_summary.hpp"
#include "margins_summary.hpp"
#include "table.hpp"
#include "true_loop.hpp"
#include "worst_design.hpp"

namespace icestab::report {

/// step_table.csv and the displayed step table (paper Table 9 generalised); with
/// `with_margins` (the store has margins) also the worst PM, delay margin and disk α per row;
/// with `steps.has_ltv` the share of runs ltv-certified, the worst r and window growth.
Table StepTableModel(const StepTable& steps, bool with_margins);
/// recommendations.csv.
Table RecommendationsTable(const StepTable& steps);
/// groups.csv and the displayed envelope summary (one row per group).
Table GroupsTable(const std::vector<GroupEnvelope>& envelopes);
/// envelopes.csv: one row per group and frozen time.
Table EnvelopesTable(const std::vector<GroupEnvelope>& envelopes);

/// hulls.csv, hull_summary.csv, clouds.csv and alpha_shapes.csv.
struct CloudTables {
  Table hulls, hull_summary, points, alpha_shapes;
};
CloudTables MakeCloudTables(const std::vector<GroupCloud>& clouds);
/// ic_points.csv: every ARS-LQR run's initial condition and whether it is stable.
Table IcPointsTable(const std::vector<RunRow>& lqr_runs);
/// stability_hulls.csv.
Table StabilityHullsTable(const std::vector<StabilityHull>& hulls);

/// comparison.csv, comparison_pairs.csv and comparison_timeseries.csv.
struct ComparisonTables {
  Table summary, pairs, timeseries;
};
/// `runs` and `results` give the recorded time series of paired runs (RESULTS/timeseries/).
ComparisonTables MakeComparisonTables(const ControllerComparison& c,
                                      const std::vector<RunRow>& runs,
                                      const std::filesystem::path& results);
/// comparison_optimal.csv and its displayed table (a store with the optimal-cost bound): per
/// variant and κ the ok runs with a bound, J/J* min, median, mean and max over them, their
/// bounds by status, and the runs whose bound lies above their J (a bug).
Table OptimalGapTable(const ControllerComparison& c);
/// The displayed table of one paired difference: per metric the two medians, the difference
/// median [p05, p95] and the share of pairs where the reference is better.
Table PairTable(const ControllerComparison& c, const PairedDifference& p);

/// true_vs_believed.csv and its displayed table: per group the believed and the true
/// certificate (max abscissa, min margin, runs held and failed, the run of least true margin).
Table TrueBesideBelievedTable(const std::vector<TrueBesideBelieved>& groups);
/// believed_holds_true_fails.csv and its displayed table: the groups of `groups` whose
/// believed certificate holds for every run while the true one fails for some, with the
/// worst run.
Table BelievedHoldsTrueFailsTable(const std::vector<TrueBesideBelieved>& groups);
/// ltv_groups.csv and its displayed table: per group the runs certified by the time-varying
/// analysis, the worst rate bound r (with its run's c), the worst window growth (run, start)
/// and the runs whose frozen-time and time-varying verdicts disagree.
Table LtvGroupsTable(const LtvComparison& c);
/// ltv_disagreements.csv and its displayed table (its first `max_rows` rows): every run whose
/// frozen-time certificates all hold while the time-varying one does not, then the reverse.
Table LtvDisagreementsTable(const LtvComparison& c, std::size_t max_rows = SIZE_MAX);
/// ltv_window_envelope.csv: per group and window start t the runs with a window at t, of them
/// those growing (ln σ_max > 0), and the five-number spread of ln σ_max(Φ(t + W, t)).
Table LtvWindowEnvelopeTable(const std::vector<GroupLtvWindowEnvelope>& envelopes);
/// The displayed summary of it: per group the runs with a series, the window starts, the range
/// of the median over time, the largest median, 95th percentile and max with their start
/// times, the least min, and the share of (run, window) pairs that grow.
Table LtvWindowEnvelopeSummaryTable(const std::vector<GroupLtvWindowEnvelope>& envelopes);
/// design_model_penalty.csv and its displayed table: each design model against the exact one.
Table DesignModelPenaltyTable(const DesignModelComparison& c);

/// margins.csv and its displayed table: per group the designs with margins, the least PM and
/// delay margin of each channel, the least simultaneous disk α with its dB and degrees, the
/// lower gain margin closest to 0 dB, the shares of designs meeting 6 dB / 60° (the paper),
/// 6 dB / 45° (MIL-F-9490D) and a delay margin above half the hold, and the worst design.
Table MarginsTable(const std::vector<GroupMargins>& groups);
/// margin_envelopes.csv: per group and frozen time the five-number spreads of the PM and
/// delay margin of each channel and of the simultaneous disk α, the designs and failures.
Table MarginEnvelopesTable(const std::vector<GroupMarginEnvelope>& envelopes);
/// The displayed summary of the margin envelopes: per group the least 5th percentile over
/// frozen time of each quantity, with its time.
Table MarginEnvelopeSummaryTable(const std::vector<GroupMarginEnvelope>& envelopes);

/// worst_designs.csv and its displayed table: each group's worst design, whether its
/// frequency response is drawn (else why not), its stored margins and the disk-margin
/// exclusion regions of the Nyquist plane.
Table WorstDesignsTable(const std::vector<WorstDesign>& designs);
/// worst_design_response.csv: the channel loops L_e(jω), L_t(jω) of each drawn design.
Table WorstDesignResponseTable(const std::vector<WorstDesign>& designs);
/// worst_design_loops.csv: the realization (A, B, C, D) of each drawn design's loop.
Table WorstDesignLoopsTable(const std::vector<WorstDesign>& designs);

}  // namespace icestab::report
