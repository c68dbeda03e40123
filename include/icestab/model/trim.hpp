// SPDX-License-Identifier: GPL-3.0-or-later
#pragma once
/// @file Level-flight trim (paper Table 5): solve for (α, δe, δt) with θ = α, q = 0 such that
/// u̇ = ẇ = q̇ = 0, by Newton's method on the exact Jacobian (automatic differentiation).

#include <numbers>
#include <string>
#include <string_view>

#include "icestab/model/aircraft.hpp"
#include "icestab/model/dynamics.hpp"

namespace icestab {

struct TrimOptions {
  double altitude_m = 1713.0;      ///< paper Table 5 / §4
  double airspeed_mps = 57.303;    ///< V = √(57.249² + 2.484²), paper Table 5
  /// Largest angle of attack accepted (the linear aerodynamics end well before stall).
  /// 15° is an engineering estimate for the Twin Otter (docs/model.md).
  double alpha_max_rad = 15.0 * std::numbers::pi / 180.0;
  double alpha_min_rad = -10.0 * std::numbers::pi / 180.0;  ///< most negative α accepted
  double tolerance = 1e-12;   ///< stop when ‖(u̇, ẇ, q̇)‖∞ ≤ tolerance·(1 + g)
  int max_iterations = 50;    ///< Newton iterations

  /// Empty when valid, else the problem.
  std::string Validate() const;
};

enum class TrimStatus {
  kOk,
  kThrottleLimit,   ///< the balance needs δt beyond the throttle limits
  kElevatorLimit,   ///< the balance needs δe beyond the elevator limits
  kAlphaLimit,      ///< the balance needs α beyond [alpha_min, alpha_max] (stall)
  kNotConverged,    ///< Newton did not converge (or a singular Jacobian)
  kBadInput,        ///< options failed Validate()
};
std::string_view ToString(TrimStatus s);

struct TrimResult {
  TrimStatus status = TrimStatus::kBadInput;
  std::string message = "not run";
  double alpha_rad = 0.0;
  double theta_rad = 0.0;
  double delta_e_rad = 0.0;
  double delta_t = 0.0;
  StateVector x = StateVector::Zero();        ///< [h, w, q, θ, u] at trim
  ControlVector u = ControlVector::Zero();    ///< [δe, δt] at trim
  double residual = 0.0;  ///< ‖f(x, u)‖₂ at the solution (all five state rates)
  int iterations = 0;
};

/// Trims `ac` with coefficients `c` (normally the clean set) in level flight.
/// Never throws; a trim that does not exist within the limits returns the corresponding
/// status with the values that the balance would need.
TrimResult Trim(const Aircraft& ac, const AeroCoefficients& c, const TrimOptions& options);

}  // namespace icestab
