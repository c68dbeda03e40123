// SPDX-License-Identifier: GPL-3.0-or-later
#pragma once
/// @file Eigenvalue clouds of a results store (Fig. 13 generalised, docs/report.md): per group
/// (variant × κ × N × loop) and kind (closed loop Ā − B̄K̄, open loop A), the convex hull of
/// every recorded eigenvalue over the whole run and per time window (CGAL, exact predicates),
/// its rightmost vertex and least-damped vertex, a bounded subsample for plotting, and an alpha
/// shape of the subsample where the cloud is far from convex. And the stability map: the
/// initial conditions of each (variant, κ, N), stable or not, with the convex hull of the
/// stable ones in each pair of perturbed dimensions.
/// Streaming: hulls are merged run by run (hull(previous hull ∪ new points)), so memory is
/// bounded by the hull and subsample sizes, not by the number of runs.

#include <array>
#include <complex>
#include <string>
#include <vector>

#include "icestab/analysis/envelope.hpp"
#include "icestab/analysis/hull.hpp"

namespace icestab {

struct CloudHull {
  std::string window;                          ///< "all" or "T0-T1" (s)
  std::vector<std::complex<double>> vertices;  ///< counter-clockwise
  std::uint64_t points = 0;                    ///< eigenvalues folded in
  std::complex<double> rightmost;              ///< vertex of largest real part
  std::complex<double> least_damped;           ///< vertex (Im > 0) of least ζ = −Re/|λ|
  double least_damping = 0.0;
};

struct GroupCloud {
  GroupKey key;
  bool closed = true;                          ///< closed loop (true) or open loop
  std::vector<CloudHull> hulls;                ///< "all" first, then the windows
  std::vector<std::complex<double>> sample;    ///< deterministic subsample, ≤ kMaxSample
  AlphaShape alpha;                            ///< of the sample
  double hull_area = 0.0;
  bool far_from_convex = false;                ///< alpha-shape area < 0.7 × hull area
};

inline constexpr std::size_t kMaxCloudSample = 4000;
inline constexpr int kCloudWindows = 4;

/// Clouds of every group of the store; `t_end_s` splits the run into kCloudWindows windows.
std::vector<GroupCloud> ComputeClouds(const ResultsReader& store, double t_end_s);

struct StabilityHull {
  std::string variant;
  double kappa = 0.0;
  int steps = 0;
  int x_dim = 0, y_dim = 0;                    ///< IC dimensions (0…4: dh, du, dα/dw, dq, dθ)
  std::vector<std::complex<double>> vertices;  ///< (x, y) as complex numbers
  int stable = 0, total = 0;
};

/// Stable runs: status ok and every frozen-time margin > 0.
bool IsStableRun(const RunRow& r);

/// Hulls of the stable initial conditions for every pair of dimensions that vary in the store.
std::vector<StabilityHull> ComputeStabilityMap(const std::vector<RunRow>& runs);

}  // namespace icestab
