// SPDX-License-Identifier: GPL-3.0-or-later
#pragma once
/// @file Scenario files (docs/campaign-format.md): a TOML file naming an aircraft, a trim
/// condition, the simulation settings and the icing, with one or more [[scenario]] tables
/// that override any of those sections key by key.

#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "icestab/model/aircraft.hpp"
#include "icestab/model/icing.hpp"
#include "icestab/model/trim.hpp"
#include "icestab/control/an_ndi.hpp"
#include "icestab/control/ars_lqr.hpp"
#include "icestab/sim/closed_loop.hpp"
#include "icestab/sim/open_loop.hpp"

namespace icestab {

/// One fully resolved run description.
struct Scenario {
  std::string name;                         ///< unique in its file; a folder name
  /// "open_loop" (trim controls held), "ars_lqr" or "an_ndi"
  std::string controller = "open_loop";
  std::filesystem::path aircraft_path;      ///< resolved path of the aircraft file
  std::shared_ptr<const Aircraft> aircraft;
  TrimOptions trim;
  IcingSchedule icing;
  SimulationOptions simulation;
  /// ars_lqr only: the design options, and the closed-loop options (references, N, control
  /// update; its `simulation` equals the field above).
  ArsLqrOptions ars_lqr;
  ClosedLoopOptions closed_loop;
  std::string weights_preset;  ///< "paper_cruise", "paper_climb" or "custom"
  /// an_ndi only: the controller's options (references and limits in closed_loop), its preset
  /// ("paper_climb", "paper_cruise") and the RK4 sub-steps of each step.
  AnNdiOptions an_ndi;
  std::string an_ndi_preset;
  int an_ndi_substeps = 1;
};

struct ScenarioFile {
  std::filesystem::path path;
  std::string description;
  std::vector<Scenario> scenarios;
};

/// Loads and validates a scenario file and the aircraft files it names. Throws InputError
/// listing every problem (file:line:column, key, value, what is allowed) before any run.
ScenarioFile LoadScenarioFile(const std::filesystem::path& path);

}  // namespace icestab
