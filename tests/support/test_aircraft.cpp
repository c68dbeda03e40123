// SPDX-License-Identifier: GPL-3.0-or-later
#include "support/test_aircraft.hpp"

namespace icestab::testing {
std::filesystem::path AircraftFile(const char* name) {
  return std::filesystem::path(ICESTAB_SOURCE_DIR) / "campaigns" / "aircraft" / name;
}
const Aircraft& TwinOtter() {
  static const Aircraft ac = LoadAircraft(AircraftFile());
  return ac;
}
}  // namespace icestab::testing
