// SPDX-License-Identifier: GPL-3.0-or-later
#pragma once
/// @file Stability envelopes from a results store (docs/report.md): per group (variant × κ × N ×
/// loop) and frozen time, the min, 5th percentile, median, 95th percentile and max across runs
/// of the closed-loop spectral abscissa, Λ, the certificate margin (−Λ − abscissa) and the
/// open-loop abscissa of the loop plant; the fraction of runs stable (abscissa < 0) at each
/// time; the worst margin with its run and time; the least-damped closed-loop mode.
/// Streaming: runs are read one at a time from the store and folded into bounded-memory,
/// mergeable quantile summaries (quantile_sketch.hpp: exact up to 512 runs per cell).

#include <cstdint>
#include <map>
#include <string>
#include <tuple>
#include <vector>

#include "icestab/analysis/quantile_sketch.hpp"
#include "icestab/campaign/results_store.hpp"

namespace icestab {

struct GroupKey {
  std::string variant;
  double kappa = 0.0;
  int steps = 0;
  int loop = 0;
  bool operator<(const GroupKey& o) const {
    return std::tie(variant, kappa, steps, loop) < std::tie(o.variant, o.kappa, o.steps, o.loop);
  }
};

/// Five-number summary of one statistic at one frozen time.
struct Spread {
  double min = 0, p05 = 0, median = 0, p95 = 0, max = 0;
  std::uint64_t n = 0;
  bool exact = true;
};

/// The spread of one sketch's values: count, exactness, min, 5th/50th/95th percentiles, max.
Spread SpreadOf(const QuantileSketch& s);

struct EnvelopeRow {
  double t = 0.0;
  Spread cl_abscissa, lambda, margin, ol_abscissa;
  double fraction_stable = 0.0;  ///< runs with closed-loop abscissa < 0 at t / runs at t
};

struct GroupEnvelope {
  GroupKey key;
  std::int64_t runs = 0;
  std::vector<EnvelopeRow> rows;  ///< by time
  double worst_margin = 0.0;
  std::int64_t worst_margin_run = -1;
  double worst_margin_t = 0.0;
  double least_damping = 0.0;        ///< min ζ = −Re λ/|λ| over complex closed-loop eigenvalues
  double least_damped_freq = 0.0;    ///< its |λ| (rad/s)
  std::int64_t least_damped_run = -1;
  double least_damped_t = 0.0;
};

/// Computes the envelopes of every group of a store (runs without frozen records are skipped).
std::vector<GroupEnvelope> ComputeEnvelopes(const ResultsReader& store);

/// One window start time of a group's envelope of ln σ_max(Φ(t + W, t)) (docs/report.md,
/// "Window growth over time"; docs/ltv.md): the spread across the group's runs whose series
/// has a window starting at t.
struct LtvWindowEnvelopeRow {
  double t_s = 0.0;      ///< window start (s)
  Spread log_growth;     ///< of ln σ_max(Φ(t + W, t)); n = the runs with a window at t
  std::int64_t growing = 0;  ///< of them, the runs whose window grows: ln σ_max > 0
};

/// A group (variant × κ × N) of runs with a stored window series.
struct GroupLtvWindowEnvelope {
  std::string variant;
  double kappa = 0.0;
  int steps = 0;
  std::int64_t runs = 0;            ///< runs with a series (the time-varying analysis)
  std::int64_t runs_no_window = 0;  ///< of them, runs shorter than one window (no window)
  std::vector<LtvWindowEnvelopeRow> rows;  ///< by start time
};

/// The envelope of ln σ_max(Φ(t + W, t)) against window start time of every group whose runs
/// have window series (ResultsReader::LtvWindows), in (variant, κ, N) order; none for a store
/// without series (ResultsReader::has_ltv_windows() false). Each cell a QuantileSketch, as the
/// abscissa envelopes: the same percentiles (5th, median, 95th) and min, max; window starts
/// are matched to the microsecond. Runs are read one at a time. Throws what
/// ResultsReader::LtvWindows throws (a damaged series file). Pure: reads the store only.
std::vector<GroupLtvWindowEnvelope> ComputeLtvWindowEnvelopes(const ResultsReader& store);

}  // namespace icestab
