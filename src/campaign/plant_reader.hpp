// SPDX-License-Identifier: GPL-3.0-or-later
#pragma once
// Readers of the plant and design-model keys of campaign and scenario files
// (docs/campaign-format.md, "Plant and design model"): [plant.dispersions], [plant.actuators],
// [plant.sensors], [plant.turbulence] and [controller.design_model] (a table, or an array of
// tables that expands into variants). Every problem is reported with file:line, the key, the
// value and what is allowed. Private to src/campaign.

#include <string>
#include <vector>

#include "icestab/campaign/dispersions.hpp"
#include "icestab/common/toml_reader.hpp"
#include "icestab/model/plant.hpp"

namespace icestab::detail {

/// [plant] without its dispersions (actuators, sensors, turbulence).
PlantSpec ReadPlant(TomlSection plant);
/// [plant.dispersions].
DispersionSpec ReadDispersions(TomlSection dispersions);

/// One reading of the design model, with the label that names its variant.
struct DesignModelReading {
  std::string label;  ///< empty for a single table
  DesignModelSpec spec;
};
/// `design_model` of a [controller] section: nothing (the default, exact), a table, or an
/// array of tables each with a unique `label` (one variant per reading).
std::vector<DesignModelReading> ReadDesignModels(TomlSection controller, bool an_ndi);

}  // namespace icestab::detail
