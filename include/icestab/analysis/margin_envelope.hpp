// SPDX-License-Identifier: GPL-3.0-or-later
#pragma once
/// @file Robustness-margin envelopes from a results store (issue 14, docs/report.md "Margin
/// envelopes"): per group (variant × κ × N) and frozen time, the min, 5th percentile, median,
/// 95th percentile and max across runs of the phase margin and the delay margin of each input
/// channel (δe, δt; loop at a time, the other loop closed) and of the simultaneous disk
/// margin α, over the designs whose margins were computed (frozen records with a margins
/// section of status ok; one per run and time, since the loops of a time carry the same
/// margins). Laid out like the abscissa envelopes (envelope.hpp) and computed the same way:
/// runs read one at a time, each cell a QuantileSketch (exact up to 512 designs per cell).

#include <cstdint>
#include <string>
#include <vector>

#include "icestab/analysis/envelope.hpp"
#include "icestab/campaign/results_reader.hpp"

namespace icestab {

/// One frozen time of a group. A +∞ margin (no gain crossover) is a value like any other (it
/// sorts last); NaN values are skipped, so each Spread's n counts its finite-or-infinite ones.
struct MarginEnvelopeRow {
  double t = 0.0;
  Spread pm_deg_e, pm_deg_t;                  ///< phase margins (deg)
  Spread delay_margin_s_e, delay_margin_s_t;  ///< delay margins (s)
  Spread disk_alpha;                          ///< simultaneous balanced disk margin α
  std::int64_t designs = 0;                   ///< runs with margins status ok at t
  std::int64_t failed = 0;  ///< runs whose margins at t could not be computed (status > 1)
};

struct GroupMarginEnvelope {
  std::string variant;
  double kappa = 0.0;
  int steps = 0;
  std::int64_t runs = 0;                ///< runs with at least one margins section
  std::vector<MarginEnvelopeRow> rows;  ///< by time
};

/// The margin envelopes of every group of a store with margins sections, in (variant, κ, N)
/// order; runs without them (margins off, AN-NDI, open loop) are skipped, so a store without
/// margins gives none. Throws what ResultsReader::Frozen throws.
/// Pure: reads the store only.
std::vector<GroupMarginEnvelope> ComputeMarginEnvelopes(const ResultsReader& store);

}  // namespace icestab
