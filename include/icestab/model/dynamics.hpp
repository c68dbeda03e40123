// SPDX-License-Identifier: GPL-3.0-or-later
#pragma once
/// @file Longitudinal equations of motion of the rigid aircraft (paper Eqs. 2–17 with
/// v = p = r = φ = ψ = 0), written once and templated on the scalar so the same code runs in
/// double and under forward-mode automatic differentiation (exact A = ∂f/∂x, B = ∂f/∂u).
/// Nothing here allocates; every function is thread-safe (the aircraft is read-only).

#include <cmath>

#include <Eigen/Core>
#include <unsupported/Eigen/AutoDiff>

#include "icestab/model/aircraft.hpp"
#include "icestab/model/atmosphere.hpp"

namespace icestab {

/// State x = [h, w, q, θ, u] in the paper's Eq. 56 order: altitude (m, up), body z velocity
/// (m/s, down), pitch rate (rad/s, nose up), pitch angle (rad), body x velocity (m/s).
inline constexpr int kNumStates = 5;
/// Controls [δe, δt]: elevator (rad, trailing edge down positive), throttle (0…1).
inline constexpr int kNumControls = 2;
enum StateIndex : int { kH = 0, kW = 1, kQ = 2, kTheta = 3, kU = 4 };
enum ControlIndex : int { kElevator = 0, kThrottle = 1 };

using StateVector = Eigen::Matrix<double, kNumStates, 1>;
using ControlVector = Eigen::Matrix<double, kNumControls, 1>;
using StateMatrix = Eigen::Matrix<double, kNumStates, kNumStates>;
using InputMatrix = Eigen::Matrix<double, kNumStates, kNumControls>;

namespace detail {
inline double Atan2(double y, double x) { return std::atan2(y, x); }
/// atan2 for forward-mode AD with the derivative type kept fixed-size: Eigen's own atan2
/// for AutoDiffScalar returns a Dynamic-size derivative vector, which allocates.
/// d atan2(y, x) = (x·dy − y·dx) / (x² + y²).
template <typename Der>
Eigen::AutoDiffScalar<typename Eigen::internal::remove_all<Der>::type::PlainObject> Atan2(
    const Eigen::AutoDiffScalar<Der>& y, const Eigen::AutoDiffScalar<Der>& x) {
  using Plain = typename Eigen::internal::remove_all<Der>::type::PlainObject;
  const double xv = x.value(), yv = y.value();
  const double inv_r2 = 1.0 / (xv * xv + yv * yv);
  return Eigen::AutoDiffScalar<Plain>(
      std::atan2(yv, xv), Plain((xv * inv_r2) * y.derivatives() - (yv * inv_r2) * x.derivatives()));
}
}  // namespace detail

/// One sample of the gust velocity of the air, in body axes (x forward, z down), m/s.
struct Gust {
  double u_mps = 0.0;  ///< u_g: along body x; positive = air moving forward (tail gust)
  double w_mps = 0.0;  ///< w_g: along body z; positive = air moving down (downdraft)
};

/// The aircraft's velocity relative to the air, and the α and V the aerodynamics see.
template <typename T>
struct AirRelativeVelocity {
  T u_mps;         ///< u − u_g
  T w_mps;         ///< w − w_g
  T airspeed_mps;  ///< V_a = √((u − u_g)² + (w − w_g)²)
  T alpha_rad;     ///< α_a = atan2(w − w_g, u − u_g)
};

/// How a gust enters the longitudinal aerodynamics: with u, w the body velocities relative to
/// the ground (the states), the forces and moment of LongitudinalDerivative are to be evaluated
/// with V and α of the air-relative velocity (u − u_g, w − w_g) — in q̄ = ½ρV_a², in α of the
/// coefficients and in q̂ = q·c̄/(2V_a) — while the kinematics (ḣ, ẋ, the q·u and q·w terms)
/// keep the ground-relative u, w. Templated on the scalar like the dynamics (AD-safe atan2).
/// @pre (u − u_g, w − w_g) ≠ 0. No allocation.
template <typename T>
AirRelativeVelocity<T> AirRelative(const T& u_mps, const T& w_mps, const Gust& gust) {
  using std::sqrt;
  const T ua = u_mps - gust.u_mps;
  const T wa = w_mps - gust.w_mps;
  return {ua, wa, sqrt(ua * ua + wa * wa), detail::Atan2(wa, ua)};
}

/// ẋ = f(x, u; C) for the coefficients C in force (clean, or iced at time t: IcingModel::At):
///   V = √(u² + w²), α = atan2(w, u), q̄S = ½ρ(h)V²S, q̂ = q·c̄/(2V)
///   X = q̄S·CX + δt·n·T_max,  Z = q̄S·CZ,  M = q̄S·c̄·Cm        (Eqs. 15–17, body axes)
///   ḣ = u sinθ − w cosθ
///   ẇ = Z/m + g cosθ + q u                                     (Eq. 4)
///   q̇ = M / I_y                                                (Eq. 6)
///   θ̇ = q                                                      (Eq. 11)
///   u̇ = X/m − g sinθ − q w                                     (Eq. 2)
/// @pre V > 0 (callers stop a run before the airspeed vanishes).
/// With a gust (u_g, w_g) (model/turbulence.hpp) the aerodynamics see the air-relative
/// velocity (u − u_g, w − w_g) — in V, α and q̂ — while the kinematics (ḣ, the q·u and q·w
/// terms) keep the ground-relative u, w. A zero gust gives the same bits as none.
template <typename T>
Eigen::Matrix<T, kNumStates, 1> LongitudinalDerivative(const Aircraft& ac,
                                                        const AeroCoefficients& c,
                                                        const Eigen::Matrix<T, kNumStates, 1>& x,
                                                        const Eigen::Matrix<T, kNumControls, 1>& u,
                                                        const Gust& gust = Gust{}) {
  using std::cos;
  using std::sin;
  using std::sqrt;
  const T& h = x[kH];
  const T& w = x[kW];
  const T& q = x[kQ];
  const T& theta = x[kTheta];
  const T& ub = x[kU];
  const T& de = u[kElevator];
  const T& dt = u[kThrottle];

  const AirRelativeVelocity<T> air = AirRelative(ub, w, gust);
  const T v2 = air.u_mps * air.u_mps + air.w_mps * air.w_mps;
  const T& v = air.airspeed_mps;
  const T& alpha = air.alpha_rad;
  const T qbar_s = (0.5 * ac.wing_area_m2) * IsaDensity(h) * v2;
  const T qhat = (0.5 * ac.mean_chord_m) * q / v;

  const T cx = c[Aero::kCX0] + c[Aero::kCXalpha] * alpha + c[Aero::kCXalpha2] * alpha * alpha;
  const T cz = c[Aero::kCZ0] + c[Aero::kCZalpha] * alpha + c[Aero::kCZq] * qhat +
               c[Aero::kCZde] * de;
  const T cm = c[Aero::kCm0] + c[Aero::kCmalpha] * alpha + c[Aero::kCmq] * qhat +
               c[Aero::kCmde] * de;

  const double inv_m = 1.0 / ac.mass_kg;
  const T fx = qbar_s * cx + ac.max_thrust_N() * dt;
  const T fz = qbar_s * cz;
  const T my = (qbar_s * ac.mean_chord_m) * cm;
  const T st = sin(theta);
  const T ct = cos(theta);

  Eigen::Matrix<T, kNumStates, 1> xdot;
  xdot[kH] = ub * st - w * ct;
  xdot[kW] = fz * inv_m + kStandardGravity * ct + q * ub;
  xdot[kQ] = my * (1.0 / ac.iyy_kgm2);
  xdot[kTheta] = q;
  xdot[kU] = fx * inv_m - kStandardGravity * st - q * w;
  return xdot;
}

/// Ground speed ẋ_ground = u cosθ + w sinθ (m/s): the ground-distance state is a pure
/// integrator of it and feeds nothing back.
inline double GroundSpeed(const StateVector& x) {
  return x[kU] * std::cos(x[kTheta]) + x[kW] * std::sin(x[kTheta]);
}

/// Climb rate ḣ = u sinθ − w cosθ (m/s), the first row of LongitudinalDerivative.
inline double ClimbRate(const StateVector& x) {
  return x[kU] * std::sin(x[kTheta]) - x[kW] * std::cos(x[kTheta]);
}

/// Angle of attack α = atan2(w, u) (rad).
inline double AngleOfAttack(const StateVector& x) { return std::atan2(x[kW], x[kU]); }
/// True airspeed V = √(u² + w²) (m/s).
inline double Airspeed(const StateVector& x) { return std::hypot(x[kU], x[kW]); }

/// f and its exact Jacobians at one point.
struct Linearization {
  StateVector f;  ///< ẋ = f(x, u)
  StateMatrix A;  ///< ∂f/∂x, 5×5
  InputMatrix B;  ///< ∂f/∂u, 5×2
};

/// Exact linearization of LongitudinalDerivative at (x, u) with the coefficients C in force,
/// by forward-mode automatic differentiation (Eigen AutoDiffScalar, 7 fixed directions).
/// No allocation; thread-safe.
void Linearize(const Aircraft& ac, const AeroCoefficients& c, const StateVector& x,
               const ControlVector& u, Linearization* out);
/// The same in a gust held constant (the plant's Jacobians at a frozen time in turbulence).
void Linearize(const Aircraft& ac, const AeroCoefficients& c, const StateVector& x,
               const ControlVector& u, const Gust& gust, Linearization* out);

}  // namespace icestab
