// SPDX-License-Identifier: GPL-3.0-or-later
#pragma once
// The worst design of each group with its frequency response (issue 14 item 4,
// docs/report.md "Worst design per group"). frozen.bin keeps each design's margins but not its
// loop (no matrices), so the report re-flies the worst design's run with icestab's own API —
// the store's campaign.toml, DescribeRun, FlightForRun, Fly, as the engine flew it — takes
// that frozen time's design from the re-flown record, checks that its margins are the stored
// ones, and evaluates the loop broken at the plant inputs, L(jω) = K̄_p (jωI − Ā_p)⁻¹ B̄_p
// (the full structure's LQR form around the plant's servo-augmented Jacobians, docs/margins.md
// "In flights"), channel by channel with the other loop closed. Private to the report
// library; thread-safe (each call flies its own runs).

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "icestab/campaign/results_reader.hpp"
#include "icestab/control/margins.hpp"
#include "margins_summary.hpp"

namespace icestab::report {

/// One frequency of a channel's loop L_i(jω), the other loop closed:
/// L_e = L_11 − L_12·L_21/(1 + L_22), L_t = L_22 − L_21·L_12/(1 + L_11) of the 2×2 L(jω)
/// (negative feedback: the critical point is −1).
struct ResponsePoint {
  double w_rad_s = 0.0;
  std::array<std::complex<double>, 2> channel;  ///< [δe, δt]
};

struct WorstDesign {
  std::string variant;
  double kappa = 0.0;
  int steps = 0;
  std::int64_t run_id = -1;
  double t = 0.0;
  /// True when the design was re-flown, reproduced (margins within kReproducedRelTol of the
  /// stored ones) and its response computed; false with `reason` saying why not.
  bool drawn = false;
  std::string reason;
  /// The stored margins of the design (frozen.bin, VisitRecordedMargins order).
  std::array<double, kNumRecordedMargins> stored{};
  /// The disk-margin peak frequency of each channel and of the simultaneous margin (rad/s),
  /// of the loop drawn (MarginAnalyzer on it), NaN when not drawn.
  std::array<double, 3> disk_w{};
  /// The loop drawn: L(s) = C (sI − A)⁻¹ B + D, n×n, n×2, 2×n, 2×2 (empty when not drawn).
  Eigen::MatrixXd A, B, C, D;
  std::vector<ResponsePoint> response;  ///< by frequency
};

/// Re-flown margins agree with the stored ones to this relative difference (the same binary
/// reproduces them bit for bit; another build of the same commit may differ in the last digits).
constexpr double kReproducedRelTol = 1e-9;

/// One entry per group of `groups` with a worst design (GroupMargins::worst_run ≥ 0), in the
/// same order. `results` is the store's folder (its campaign.toml is re-loaded). Never throws
/// for a run that cannot be re-flown or reproduced: that design is not drawn and its reason
/// says why (campaign file unreadable, changed, a sequential structure, a re-flight that
/// differs from the store).
std::vector<WorstDesign> ReflyWorstDesigns(const ResultsReader& store,
                                           const std::filesystem::path& results,
                                           const std::vector<GroupMargins>& groups);

/// The frequencies of a response: 40 per decade from 1e-4 to 1e3 rad/s, and each given
/// frequency (finite and positive) inserted exactly, sorted, without duplicates.
std::vector<double> ResponseGrid(const std::vector<double>& exact_w);

}  // namespace icestab::report
