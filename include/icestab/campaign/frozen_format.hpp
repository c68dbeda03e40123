// SPDX-License-Identifier: GPL-3.0-or-later
#pragma once
/// @file The frozen-time records of a run in frozen.bin format (docs/results-format.md,
/// "Frozen record"): 48 bytes per frozen time and loop, then the eigenvalues as float pairs.
/// Pure functions, thread-safe.

#include <array>
#include <complex>
#include <string>
#include <vector>

#include "icestab/campaign/campaign.hpp"
#include "icestab/sim/closed_loop.hpp"

namespace icestab {

/// One frozen-time record as stored in frozen.bin (docs/results-format.md).
struct FrozenEntry {
  double t = 0.0;
  int loop = 0;
  int care_status = 0;   ///< CareStatus as an integer
  int care_path = 0;     ///< CarePath as an integer
  double lambda = 0.0;
  double closed_abscissa = 0.0;
  double certificate_margin = 0.0;
  double care_residual = 0.0;
  /// Eigenvalues (float precision) of the loop plant A_i and of Ā_i − B̄_iK̄_i; empty when
  /// the campaign records abscissas only.
  std::vector<std::complex<float>> eig_plant;
  std::vector<std::complex<float>> eig_closed;
  /// The true loop (the applied gain on the plant, docs/plant.md). When the record has no true
  /// section (the plant was the design model at that time) these are the believed values.
  bool true_computed = false;
  double true_cl_abscissa = 0.0;
  double true_certificate_margin = 0.0;
  std::vector<std::complex<float>> eig_true;
  /// With analysis.margins: the margins of the loop as flown at t (MarginStatus as an integer;
  /// the values in VisitRecordedMargins order, control/margins.hpp); status 0 (not run) and
  /// NaN values otherwise.
  int margins_status = 0;
  std::array<double, kNumRecordedMargins> margins{};
};

/// Appends a run's frozen-time records in frozen.bin format (nothing for kNone; abscissas
/// without eigenvalues for kAbscissa).
void EncodeFrozen(const std::vector<FrozenRecord>& frozen, FrozenRecording mode,
                  std::string* out);

/// Decodes a frozen blob (the run's records in frozen.bin format); a truncated final record
/// is dropped.
std::vector<FrozenEntry> DecodeFrozen(const std::string& blob);

}  // namespace icestab
