// SPDX-License-Identifier: GPL-3.0-or-later
#pragma once
#include <filesystem>
#include "icestab/model/aircraft.hpp"

namespace icestab::testing {
/// campaigns/aircraft/<name> of the source tree.
std::filesystem::path AircraftFile(const char* name = "twin_otter.toml");
/// The shipped Twin Otter (calibrated intercepts), loaded once.
const Aircraft& TwinOtter();
}  // namespace icestab::testing
