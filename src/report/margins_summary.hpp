// SPDX-License-Identifier: GPL-3.0-or-later
#pragma once
// The report's robustness margins (issue 14, docs/margins.md, docs/report.md "Robustness
// margins"): per group (variant, κ, N) the worst margins over the frozen-time designs of its
// ARS-LQR runs, the share of designs meeting the paper's claim and MIL-F-9490D, the share
// whose delay margin exceeds half the 0.1 s hold, and the worst design. Computed from the
// frozen records' margins sections (ResultsReader::Frozen). Private to the report library;
// pure, thread-safe.

#include <cstdint>
#include <string>
#include <vector>

#include "icestab/campaign/results_reader.hpp"
#include "icestab/campaign/run_row.hpp"

namespace icestab::report {

/// The paper's claim (§4): |GM| ≥ 6 dB both ways on both channels and PM ≥ 60°.
constexpr double kPaperGainMarginDb = 6.0;
constexpr double kPaperPhaseMarginDeg = 60.0;
/// MIL-F-9490D's requirement: 6 dB and 45°.
constexpr double kMilGainMarginDb = 6.0;
constexpr double kMilPhaseMarginDeg = 45.0;
/// Half the 0.1 s hold of the paper campaigns: a zero-order hold at the simulation step acts
/// as a delay of about half a step, so a delay margin above it keeps the held loop stable.
constexpr double kHoldDelayS = 0.05;

/// One group's margins over its designs: the frozen times (one per run and time; a time's
/// records of several loops carry the same margins) whose margins section has status ok.
/// Minima and maxima skip NaN and are NaN without designs.
struct GroupMargins {
  std::string variant;
  double kappa = 0.0;
  int steps = 0;
  int designs = 0;         ///< frozen times with margins status ok
  int designs_failed = 0;  ///< frozen times whose margins could not be computed (status > 1)
  double min_pm_deg_e = 0.0, min_pm_deg_t = 0.0;
  double min_delay_margin_s_e = 0.0, min_delay_margin_s_t = 0.0;
  /// The least simultaneous disk α, with that design's disk gain (dB) and phase (deg) margin.
  double min_disk_alpha = 0.0, its_disk_gm_db = 0.0, its_disk_pm_deg = 0.0;
  double max_gm_low_db = 0.0;  ///< max over designs and channels of gm_low (closest to 0 dB)
  int meets_paper = 0;         ///< gm_low ≤ −6, gm_high ≥ 6 and PM ≥ 60° on both channels
  int meets_mil = 0;           ///< the same with 6 dB / 45°
  int delay_above_hold = 0;    ///< min(delay margin e, t) > kHoldDelayS
  /// The design of least PM over both channels (the first on ties; -1 without designs), with
  /// its least delay margin over both channels (NaN when either channel's is NaN).
  std::int64_t worst_run = -1;
  double worst_t = 0.0, worst_pm_deg = 0.0, worst_delay_margin_s = 0.0;
};

/// Whether some frozen record of `lqr_runs` in `store` has a margins section (status ≠ 0).
/// Reads runs until it finds one.
bool HasMargins(const ResultsReader& store, const std::vector<RunRow>& lqr_runs);

/// One row per group of `lqr_runs` (ARS-LQR runs), in (variant, κ, N) order; runs read in
/// the order given. Throws what ResultsReader::Frozen throws.
std::vector<GroupMargins> SummarizeMargins(const ResultsReader& store,
                                           const std::vector<RunRow>& lqr_runs);

}  // namespace icestab::report
