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
IcingModel TwinOtterIce(double kappa, IcingConfiguration c) {
  IcingSchedule s;
  s.kappa = kappa;
  s.configuration = c;
  return IcingModel(TwinOtter(), s);
}
}  // namespace icestab::testing
