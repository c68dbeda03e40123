// SPDX-License-Identifier: GPL-3.0-or-later
#pragma once
/// @file ISA (1976 U.S. Standard Atmosphere) troposphere, templated on the scalar so the
/// dynamics differentiate through ρ(h) (∂f/∂h ≠ 0). No allocation; thread-safe.

#include <cmath>

namespace icestab {

inline constexpr double kStandardGravity = 9.80665;      ///< g0, m/s²
inline constexpr double kIsaSeaLevelTemperature = 288.15; ///< T0, K
inline constexpr double kIsaSeaLevelPressure = 101325.0;  ///< p0, Pa
inline constexpr double kIsaLapseRate = 0.0065;           ///< L, K/m (troposphere)
inline constexpr double kAirGasConstant = 287.05287;      ///< R, J/(kg K)
inline constexpr double kIsaTropopause = 11000.0;         ///< top of the troposphere, m

/// ISA troposphere density ρ(h) = ρ0·(1 − L·h/T0)^(g0/(R·L) − 1), ρ0 = p0/(R·T0) = 1.225 kg/m³.
/// @param altitude_m geopotential altitude; the formula is the troposphere's (valid below
///        11 km); it is evaluated as is above, and callers bound h (divergence checks).
template <typename T>
T IsaDensity(const T& altitude_m) {
  using std::pow;
  constexpr double kRho0 = kIsaSeaLevelPressure / (kAirGasConstant * kIsaSeaLevelTemperature);
  constexpr double kExponent = kStandardGravity / (kAirGasConstant * kIsaLapseRate) - 1.0;
  return kRho0 * pow(1.0 - (kIsaLapseRate / kIsaSeaLevelTemperature) * altitude_m, kExponent);
}

/// ISA troposphere temperature T(h) = T0 − L·h (K).
inline double IsaTemperature(double altitude_m) {
  return kIsaSeaLevelTemperature - kIsaLapseRate * altitude_m;
}

/// ISA troposphere pressure p(h) = p0·(T/T0)^(g0/(R·L)) (Pa).
inline double IsaPressure(double altitude_m) {
  return kIsaSeaLevelPressure *
         std::pow(IsaTemperature(altitude_m) / kIsaSeaLevelTemperature,
                  kStandardGravity / (kAirGasConstant * kIsaLapseRate));
}

}  // namespace icestab
