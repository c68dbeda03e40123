// SPDX-License-Identifier: GPL-3.0-or-later
#pragma once
/// @file Running one scenario (trim, then simulate) and writing its outputs
/// (docs/results-format.md): DIR/<scenario>/timeseries.csv and summary.json.

#include <filesystem>
#include <string>
#include <vector>

#include "icestab/campaign/scenario.hpp"
#include "icestab/model/trim.hpp"
#include "icestab/sim/an_ndi_loop.hpp"
#include "icestab/sim/open_loop.hpp"

namespace icestab {

struct ScenarioOutcome {
  TrimResult trim;
  OpenLoopResult run;        ///< open_loop scenarios; empty when the trim failed
  ClosedLoopResult closed;   ///< ars_lqr and an_ndi scenarios
  std::vector<AnNdiDiagnostic> an_ndi;  ///< an_ndi scenarios: the diagnostics per sample
  /// "ok", "diverged", "stalled", "riccati_failed", "saturated", "ndi_singular" or
  /// "trim_failed"
  std::string status;
  std::string message;
};

/// Trims the scenario's aircraft (clean) and runs it. Never throws for numerical trouble.
ScenarioOutcome RunScenario(const Scenario& scenario);

/// CSV text: header `t,h,w,q,theta,u,alpha,V,delta_e,delta_t,x,ice`, one row per sample,
/// numbers in shortest exact form.
std::string TimeSeriesCsv(const std::vector<TimeSample>& samples);

/// Changes from the first to the last sample: Δh (m), ΔV (m/s), Δα (deg).
struct EndChanges {
  double delta_h_m = 0.0;
  double delta_v_mps = 0.0;
  double delta_alpha_deg = 0.0;
};
EndChanges ComputeEndChanges(const std::vector<TimeSample>& samples);

/// Closed-loop CSV: the open-loop columns plus `mu_e,mu_t,Lambda,sat_e,sat_t,w_cmd,q_cmd`.
std::string ClosedLoopTimeSeriesCsv(const std::vector<ClosedLoopSample>& samples);

/// One row per frozen time and loop (docs/results-format.md, frozen.csv).
std::string FrozenCsv(const Scenario& scenario, const std::vector<FrozenRecord>& frozen);

/// One JSON line per frozen time and loop with scenario, t, loop, Abar (unshifted), Bbar, Q,
/// R, Lambda, K, P (row-major nested arrays), for outside recomputation (--dump-frozen).
std::string FrozenJsonLines(const Scenario& scenario, const std::vector<FrozenRecord>& frozen);

/// AN-NDI diagnostics CSV (docs/results-format.md, an_ndi.csv): t, observer errors, RBF
/// estimates and the true icing disturbance per channel, weight norms, the cascade commands,
/// the g condition, Φ, the 12 weights and the 24 centre coordinates.
std::string AnNdiCsv(const std::vector<AnNdiDiagnostic>& rows);

/// Writes dir/<name>/timeseries.csv and dir/<name>/summary.json (and frozen.csv for
/// ars_lqr, an_ndi.csv for an_ndi), each atomically.
/// Throws std::runtime_error (with the path and reason) when the folder is not writable.
void WriteScenarioOutputs(const std::filesystem::path& dir, const Scenario& scenario,
                          const ScenarioOutcome& outcome);

}  // namespace icestab
