// SPDX-License-Identifier: GPL-3.0-or-later
#pragma once
/// @file The outputs of one flown scenario (docs/results-format.md):
/// DIR/<scenario>/timeseries.csv, summary.json, and frozen.csv (ARS-LQR) or an_ndi.csv
/// (AN-NDI); and the CSV forms of time series, frozen-time designs and AN-NDI diagnostics
/// that campaign stores share.

#include <filesystem>
#include <string>
#include <vector>

#include "icestab/sim/flight.hpp"

namespace icestab {

/// The open loop's CSV text: header `t,h,w,q,theta,u,alpha,V,delta_e,delta_t,x,ice`, one row
/// per sample (its `base`), numbers in shortest exact form.
std::string TimeSeriesCsv(const std::vector<ClosedLoopSample>& samples);

/// Changes from the first to the last sample: Δh (m), ΔV (m/s), Δα (deg).
struct EndChanges {
  double delta_h_m = 0.0;
  double delta_v_mps = 0.0;
  double delta_alpha_deg = 0.0;
};
EndChanges ComputeEndChanges(const std::vector<ClosedLoopSample>& samples);

/// Closed-loop CSV: the open-loop columns plus `mu_e,mu_t,Lambda,sat_e,sat_t,w_cmd,q_cmd`.
std::string ClosedLoopTimeSeriesCsv(const std::vector<ClosedLoopSample>& samples);

/// One row per frozen time and loop (docs/results-format.md, frozen.csv).
std::string FrozenCsv(const FlightSpec& scenario, const std::vector<FrozenRecord>& frozen);

/// The time-varying analysis' windows (analysis.ltv, docs/ltv.md): t_s, ln σ_max(Φ(t + W, t)),
/// σ_max, one row per window.
std::string LtvWindowsCsv(const ClosedLoopResult& loop);

/// One JSON line per frozen time and loop with scenario, t, loop, Abar (unshifted), Bbar, Q,
/// R, Lambda, K, P (row-major nested arrays), for outside recomputation (--dump-frozen).
std::string FrozenJsonLines(const FlightSpec& scenario,
                            const std::vector<FrozenRecord>& frozen);

/// AN-NDI diagnostics CSV (docs/results-format.md, an_ndi.csv): t, observer errors, RBF
/// estimates and the true icing disturbance per channel, weight norms, the cascade commands,
/// the g condition, Φ, the 12 weights and the 24 centre coordinates.
std::string AnNdiCsv(const std::vector<AnNdiDiagnostic>& rows);

/// Writes dir/<name>/timeseries.csv and dir/<name>/summary.json (and frozen.csv for
/// ars_lqr, an_ndi.csv for an_ndi), each atomically.
/// Throws std::runtime_error (with the path and reason) when the folder is not writable.
void WriteScenarioOutputs(const std::filesystem::path& dir, const FlightSpec& scenario,
                          const FlightResult& result);

}  // namespace icestab
