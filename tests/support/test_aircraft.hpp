// SPDX-License-Identifier: GPL-3.0-or-later
#pragma once
#include <filesystem>
#include "icestab/model/aircraft.hpp"
#include "icestab/model/icing.hpp"
#include "icestab/model/trim.hpp"
#include "icestab/sim/open_loop.hpp"

namespace icestab::testing {
/// campaigns/aircraft/<name> of the source tree.
std::filesystem::path AircraftFile(const char* name = "twin_otter.toml");
/// The shipped Twin Otter (calibrated intercepts), loaded once.
const Aircraft& TwinOtter();
/// Ice of severity κ on the Twin Otter, growing from 1 s to 100 s (the paper's schedule).
IcingModel TwinOtterIce(double kappa,
                        IcingConfiguration c = IcingConfiguration::kWingAndTail);
/// The Twin Otter's clean trim at 1713 m and 57.303 m/s, and the full state starting there.
struct TrimStart {
  TrimResult trim = Trim(TwinOtter(), TwinOtter().aero, TrimOptions{});
  FullState x0 = [this] {
    FullState x;
    x << trim.x, 0.0;
    return x;
  }();
};
}  // namespace icestab::testing
