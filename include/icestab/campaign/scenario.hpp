// SPDX-License-Identifier: GPL-3.0-or-later
#pragma once
/// @file Scenario files (docs/campaign-format.md): a TOML file naming an aircraft, a trim
/// condition, the simulation settings and the icing, with one or more [[scenario]] tables
/// that override any of those sections key by key. Each scenario is one flight
/// (sim/flight.hpp), flown by Fly().

#include <filesystem>
#include <string>
#include <vector>

#include "icestab/sim/flight.hpp"

namespace icestab {

struct ScenarioFile {
  std::filesystem::path path;
  std::string description;
  std::vector<FlightSpec> scenarios;  ///< one flight per [[scenario]] table (or the file's one)
};

/// Loads and validates a scenario file and the aircraft files it names. Throws InputError
/// listing every problem (file:line:column, key, value, what is allowed) before any run.
ScenarioFile LoadScenarioFile(const std::filesystem::path& path);

}  // namespace icestab
