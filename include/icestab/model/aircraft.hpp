// SPDX-License-Identifier: GPL-3.0-or-later
#pragma once
/// @file Aircraft parameters (geometry, mass, body-axis aerodynamics, thrust, limits, icing
/// data) and their loader. Immutable once loaded; shared read-only across threads.

#include <array>
#include <filesystem>
#include <string>
#include <string_view>

namespace icestab {

/// The aerodynamic coefficients of the longitudinal model (docs/model.md, "Aerodynamics"):
///   CX = CX0 + CX_alpha·α + CX_alpha2·α²
///   CZ = CZ0 + CZ_alpha·α + CZ_q·q̂ + CZ_de·δe
///   Cm = Cm0 + Cm_alpha·α + Cm_q·q̂ + Cm_de·δe,   q̂ = q·c̄/(2V)
/// Body axes, per rad. Paper Table 6 names the same Cx, Cz, Cm.
enum class Aero : int {
  kCX0, kCXalpha, kCXalpha2,
  kCZ0, kCZalpha, kCZq, kCZde,
  kCm0, kCmalpha, kCmq, kCmde,
};
inline constexpr int kNumAero = 11;
/// File key of each coefficient, in Aero order ("CX0", "CX_alpha", ...).
inline constexpr std::array<std::string_view, kNumAero> kAeroNames = {
    "CX0", "CX_alpha", "CX_alpha2", "CZ0", "CZ_alpha", "CZ_q",
    "CZ_de", "Cm0", "Cm_alpha", "Cm_q", "Cm_de"};

/// A full set of the 11 coefficients (or of 11 per-coefficient icing factors).
struct AeroCoefficients {
  std::array<double, kNumAero> value{};
  double operator[](Aero a) const { return value[static_cast<int>(a)]; }
  double& operator[](Aero a) { return value[static_cast<int>(a)]; }
};

/// Elevator and throttle limits (paper Table 3: elevator ±25°; throttle 0…1).
struct ControlLimits {
  double elevator_min_rad = 0.0;
  double elevator_max_rad = 0.0;
  double throttle_min = 0.0;
  double throttle_max = 0.0;
};

/// Icing data of the aircraft (paper §2.3, Table 6; UIUC k′ factors).
struct IcingData {
  /// Signed fractional change per κ = 1, ice on wing and tail (paper Table 6, κ = 1 row).
  AeroCoefficients table6_delta;
  /// Bragg/UIUC η_ref: the η_ice that corresponds to κ = 1 (0.0675).
  double eta_ref = 0.0;
  /// UIUC k′ factors, C_iced = C_clean·(1 + η·k′), for ice on the wing, the tail, and both.
  AeroCoefficients k_wing, k_tail, k_all;
};

/// Everything the longitudinal model needs. SI units, angles in rad.
struct Aircraft {
  std::string name;
  std::filesystem::path source;  ///< file it was loaded from

  double wing_area_m2 = 0.0;   ///< S
  double wing_span_m = 0.0;    ///< b
  double mean_chord_m = 0.0;   ///< c̄
  double weight_N = 0.0;       ///< W
  double mass_kg = 0.0;        ///< m = W / g0 (derived)
  double iyy_kgm2 = 0.0;       ///< I_y
  AeroCoefficients aero;       ///< clean coefficients
  int engines = 0;                       ///< n
  double max_thrust_per_engine_N = 0.0;  ///< T_max, paper Table 4
  ControlLimits limits;
  IcingData icing;

  /// Total thrust at full throttle, n·T_max (N).
  double max_thrust_N() const { return engines * max_thrust_per_engine_N; }
};

/// Loads an aircraft TOML file (format: docs/model.md, "Aircraft file").
/// Rejects a missing file, a TOML syntax error, an unknown key, a missing key, a wrong type or
/// a non-physical value; throws one InputError listing every problem of the file with
/// file:line:column, key, the value given and what is allowed.
Aircraft LoadAircraft(const std::filesystem::path& path);

}  // namespace icestab
