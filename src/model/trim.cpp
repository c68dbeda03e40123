// SPDX-License-Identifier: GPL-3.0-or-later
#include "icestab/model/trim.hpp"

#include <cmath>
#include <sstream>

#include <Eigen/LU>
#include <unsupported/Eigen/AutoDiff>

namespace icestab {
namespace {

using Unknowns = Eigen::Vector3d;  // [α, δe, δt]
using Dual = Eigen::AutoDiffScalar<Eigen::Vector3d>;

// The state of level flight at airspeed V and angle of attack α: θ = α, q = 0.
template <typename T>
Eigen::Matrix<T, kNumStates, 1> LevelState(const T& alpha, double altitude_m, double v) {
  using std::cos;
  using std::sin;
  Eigen::Matrix<T, kNumStates, 1> x;
  x[kH] = T(altitude_m);
  x[kW] = v * sin(alpha);
  x[kQ] = T(0.0);
  x[kTheta] = alpha;
  x[kU] = v * cos(alpha);
  return x;
}

double Deg(double rad) { return rad * 180.0 / std::numbers::pi; }

}  // namespace

std::string_view ToString(TrimStatus s) {
  switch (s) {
    case TrimStatus::kOk: return "ok";
    case TrimStatus::kThrottleLimit: return "throttle_limit";
    case TrimStatus::kElevatorLimit: return "elevator_limit";
    case TrimStatus::kAlphaLimit: return "alpha_limit";
    case TrimStatus::kNotConverged: return "not_converged";
    case TrimStatus::kBadInput: return "bad_input";
  }
  return "?";
}

std::string TrimOptions::Validate() const {
  if (!std::isfinite(altitude_m) || altitude_m < -500.0 || altitude_m > kIsaTropopause) {
    return "altitude must lie in [-500, 11000] m (ISA troposphere)";
  }
  if (!std::isfinite(airspeed_mps) || airspeed_mps <= 0.0) return "airspeed must be > 0 m/s";
  if (!(alpha_min_rad < alpha_max_rad)) return "alpha_min must be below alpha_max";
  if (!(tolerance > 0.0)) return "tolerance must be > 0";
  if (max_iterations < 1) return "max_iterations must be >= 1";
  return {};
}

TrimResult Trim(const Aircraft& ac, const AeroCoefficients& c, const TrimOptions& options) {
  TrimResult result;
  if (std::string problem = options.Validate(); !problem.empty()) {
    result.message = problem;
    return result;
  }
  const double v = options.airspeed_mps;
  // Start from the lift balance with the linear lift slope and a mid-range elevator.
  Unknowns z(0.05, 0.0, 0.1);
  const double scale = options.tolerance * (1.0 + kStandardGravity);
  bool converged = false;
  Eigen::Vector3d r = Eigen::Vector3d::Zero();
  for (int it = 0; it < options.max_iterations; ++it) {
    const Dual alpha(z[0], 3, 0);
    Eigen::Matrix<Dual, kNumControls, 1> u;
    u[kElevator] = Dual(z[1], 3, 1);
    u[kThrottle] = Dual(z[2], 3, 2);
    const Eigen::Matrix<Dual, kNumStates, 1> x = LevelState(alpha, options.altitude_m, v);
    const Eigen::Matrix<Dual, kNumStates, 1> f = LongitudinalDerivative<Dual>(ac, c, x, u);
    const Dual* rows[3] = {&f[kU], &f[kW], &f[kQ]};
    Eigen::Matrix3d J;
    for (int i = 0; i < 3; ++i) {
      r[i] = rows[i]->value();
      J.row(i) = rows[i]->derivatives().transpose();
    }
    result.iterations = it + 1;
    if (r.lpNorm<Eigen::Infinity>() <= scale) {
      converged = true;
      break;
    }
    const Eigen::PartialPivLU<Eigen::Matrix3d> lu(J);
    if (!(std::abs(lu.determinant()) > 0.0)) break;
    z -= lu.solve(r);
    if (!z.allFinite() || std::abs(z[0]) > 1.0) break;  // α beyond ±57°: no level trim
  }

  result.alpha_rad = z[0];
  result.theta_rad = z[0];
  result.delta_e_rad = z[1];
  result.delta_t = z[2];
  result.x = LevelState(z[0], options.altitude_m, v);
  result.u = ControlVector(z[1], z[2]);
  if (result.x.allFinite()) {
    result.residual = LongitudinalDerivative<double>(ac, c, result.x, result.u).norm();
  } else {
    result.residual = std::numeric_limits<double>::infinity();
  }

  std::ostringstream msg;
  msg.precision(4);
  if (!converged) {
    result.status = TrimStatus::kNotConverged;
    msg << "no level trim found at h = " << options.altitude_m << " m, V = " << v
        << " m/s after " << result.iterations << " Newton iterations (|residual| "
        << r.lpNorm<Eigen::Infinity>() << ")";
  } else if (z[0] > options.alpha_max_rad || z[0] < options.alpha_min_rad) {
    result.status = TrimStatus::kAlphaLimit;
    msg << "level trim needs alpha = " << Deg(z[0]) << " deg, outside the allowed ["
        << Deg(options.alpha_min_rad) << ", " << Deg(options.alpha_max_rad) << "] deg";
  } else if (z[2] > ac.limits.throttle_max || z[2] < ac.limits.throttle_min) {
    result.status = TrimStatus::kThrottleLimit;
    msg << "level trim needs throttle " << z[2] << ", outside the limits ["
        << ac.limits.throttle_min << ", " << ac.limits.throttle_max << "]";
  } else if (z[1] > ac.limits.elevator_max_rad || z[1] < ac.limits.elevator_min_rad) {
    result.status = TrimStatus::kElevatorLimit;
    msg << "level trim needs elevator " << z[1] << " rad, outside the limits ["
        << ac.limits.elevator_min_rad << ", " << ac.limits.elevator_max_rad << "] rad";
  } else {
    result.status = TrimStatus::kOk;
    msg << "trimmed in " << result.iterations << " Newton iterations";
  }
  result.message = msg.str();
  return result;
}

}  // namespace icestab
