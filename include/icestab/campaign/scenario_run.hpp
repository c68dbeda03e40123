// SPDX-License-Identifier: GPL-3.0-or-later
#pragma once
/// @file Running one scenario (trim, then simulate) and writing its outputs
/// (docs/results-format.md): DIR/<scenario>/timeseries.csv and summary.json.

#include <filesystem>
#include <string>
#include <vector>

#include "icestab/campaign/scenario.hpp"
#include "icestab/model/trim.hpp"
#include "icestab/sim/open_loop.hpp"

namespace icestab {

struct ScenarioOutcome {
  TrimResult trim;
  OpenLoopResult run;      ///< empty when the trim failed
  std::string status;      ///< "ok", "diverged", "stalled" or "trim_failed"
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

/// Writes dir/<name>/timeseries.csv and dir/<name>/summary.json, each atomically.
/// Throws std::runtime_error (with the path and reason) when the folder is not writable.
void WriteScenarioOutputs(const std::filesystem::path& dir, const Scenario& scenario,
                          const ScenarioOutcome& outcome);

}  // namespace icestab
