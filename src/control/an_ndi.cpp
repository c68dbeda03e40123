// SPDX-License-Identifier: GPL-3.0-or-later
#include "icestab/control/an_ndi.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <sstream>

namespace icestab {

std::string_view ChannelName(int channel) {
  switch (channel) {
    case kChannelU: return "u";
    case kChannelW: return "w";
    case kChannelQ: return "q";
  }
  return "?";
}

std::string_view ToString(AltitudeLaw a) {
  return a == AltitudeLaw::kClimbRate ? "climb_rate" : "pitch";
}

// ---------------------------------------------------------------- RBF pieces

void RunningZScore::Update(const RbfInput& x) {
  ++n_;
  const RbfInput delta = x - mean_;
  mean_ += delta / static_cast<double>(n_);
  m2_ += delta.cwiseProduct(x - mean_);
}

RbfInput RunningZScore::StdDev() const {
  if (n_ < 2) return RbfInput::Zero();
  return (m2_ / static_cast<double>(n_ - 1)).cwiseMax(0.0).cwiseSqrt();
}

RbfInput RunningZScore::Z(const RbfInput& x) const {
  const RbfInput sd = StdDev().cwiseMax(floors_);
  return (x - mean_).cwiseQuotient(sd);
}

int OnlineKMeans::Update(const RbfInput& z) {
  int best = 0;
  double best_d2 = (z - centres_.col(0)).squaredNorm();
  for (int j = 1; j < kRbfUnits; ++j) {
    const double d2 = (z - centres_.col(j)).squaredNorm();
    if (d2 < best_d2) {
      best_d2 = d2;
      best = j;
    }
  }
  ++counts_[best];
  centres_.col(best) += (z - centres_.col(best)) / static_cast<double>(counts_[best]);
  return best;
}

RbfFeatures GaussianFeatures(const RbfInput& z, const RbfCentres& centres,
                             const std::array<double, kRbfUnits>& widths) {
  RbfFeatures phi;
  for (int j = 0; j < kRbfUnits; ++j) {
    phi[j] = std::exp(-0.5 * (z - centres.col(j)).squaredNorm() / widths[j]);
  }
  return phi;
}

RbfCentres DefaultInitialCentres() {
  RbfCentres c;
  const double s[kRbfUnits] = {-1.5, -0.5, 0.5, 1.5};
  const double inv = 1.0 / std::sqrt(static_cast<double>(kRbfInputs));
  for (int j = 0; j < kRbfUnits; ++j) c.col(j).setConstant(s[j] * inv);
  return c;
}

// ---------------------------------------------------------------- options

std::string AnNdiOptions::Validate() const {
  auto positive = [](double v) { return std::isfinite(v) && v > 0.0; };
  if (!positive(k_u) || !positive(k_h) || !positive(k_theta) || !positive(k_q)) {
    return "cascade gains k_u, k_h, k_theta, k_q must be > 0";
  }
  if (!positive(max_climb_rate_mps)) return "max_climb_rate must be > 0 m/s";
  if (!positive(max_pitch_command_rad)) return "max_pitch_command must be > 0 rad";
  for (int i = 0; i < kNdiChannels; ++i) {
    if (!positive(k_a[i])) return "observer gains k_a must be > 0";
    if (!(std::isfinite(k_b[i]) && k_b[i] >= 0.0)) return "k_b must be >= 0";
    if (!positive(p[i])) return "P entries must be > 0";
  }
  if (!positive(gamma)) return "gamma must be > 0";
  if (!(std::isfinite(sigma) && sigma >= 0.0)) return "sigma must be >= 0";
  for (double w : widths) {
    if (!positive(w)) return "RBF widths must be > 0";
  }
  for (double f : zscore_floor) {
    if (!positive(f)) return "z-score floors must be > 0";
  }
  if (!positive(singular_tolerance)) return "singular_tolerance must be > 0";
  return {};
}

AnNdiOptions PaperClimbAnNdi() { return AnNdiOptions{}; }

AnNdiOptions PaperCruiseAnNdi() {
  AnNdiOptions o;
  o.k_q = 0.55;
  o.k_a = {1.23, 1.23, 0.5};
  return o;
}

// ---------------------------------------------------------------- controller

AffineChannels NominalAffine(const Aircraft& ac, const StateVector& x) {
  // The model is affine in u (Eq. 18): f = F(x, 0) and g's columns F(x, e_j) − F(x, 0) are
  // exact up to rounding; the unit steps keep that rounding at the level of F itself.
  const StateVector f0 = LongitudinalDerivative<double>(ac, ac.aero, x, ControlVector::Zero());
  const StateVector fe =
      LongitudinalDerivative<double>(ac, ac.aero, x, ControlVector(1.0, 0.0));
  const StateVector ft =
      LongitudinalDerivative<double>(ac, ac.aero, x, ControlVector(0.0, 1.0));
  AffineChannels a;
  for (int i = 0; i < kNdiChannels; ++i) {
    const int s = kChannelState[i];
    a.f[i] = f0[s];
    a.g(i, kElevator) = fe[s] - f0[s];
    a.g(i, kThrottle) = ft[s] - f0[s];
  }
  return a;
}

AnNdiController::AnNdiController(const Aircraft& ac, const AnNdiOptions& options,
                                 const StateVector& x0)
    : ac_(&ac),
      options_(options),
      theta_trim_(x0[kTheta]),
      zscore_(RbfInput(options.zscore_floor.data())),
      kmeans_(DefaultInitialCentres()) {
  if (std::string problem = options.Validate(); !problem.empty()) {
    throw std::invalid_argument("AnNdiController: " + problem);
  }
  for (int i = 0; i < kNdiChannels; ++i) state_.x_a[i] = x0[kChannelState[i]];
}

ChannelVector AnNdiController::DisturbanceEstimate(const AdaptiveState& s) const {
  if (!options_.adapt) return ChannelVector::Zero();
  return s.w.transpose() * last_.phi;
}

bool AnNdiController::Sample(const StateVector& x, const ControlVector& u_prev, double h_ref,
                             double u_ref, ControlVector* u) {
  const AnNdiOptions& o = options_;
  // RBF input, statistics, centres, features (Table 2, steps 3.5–3.6.2).
  RbfInput X;
  X << x[kU], x[kW], x[kQ], x[kTheta], u_prev[kElevator], u_prev[kThrottle];
  zscore_.Update(X);
  const RbfInput z = zscore_.Z(X);
  kmeans_.Update(z);
  last_.phi = GaussianFeatures(z, kmeans_.centres(), o.widths);

  // The cascade: altitude → pitch → pitch rate, and velocity.
  const double alpha = AngleOfAttack(x);
  const double v = Airspeed(x);
  const double e_h = h_ref - x[kH];
  if (o.altitude_law == AltitudeLaw::kClimbRate) {
    last_.climb_cmd = std::clamp(o.k_h * e_h, -o.max_climb_rate_mps, o.max_climb_rate_mps);
    last_.theta_cmd = alpha + std::asin(std::clamp(last_.climb_cmd / v, -1.0, 1.0));
  } else {
    last_.climb_cmd = 0.0;
    last_.theta_cmd = theta_trim_ + std::clamp(o.k_h * e_h, -o.max_pitch_command_rad,
                                               o.max_pitch_command_rad);
  }
  last_.q_cmd = o.k_theta * (last_.theta_cmd - x[kTheta]);
  last_.x_d << u_ref, x[kW], last_.q_cmd;
  last_.xdot_d << o.k_u * (u_ref - x[kU]), 0.0, o.k_q * (last_.q_cmd - x[kQ]);

  // Eq. 31 on the inverted channels u̇ (row 0) and q̇ (row 2).
  const AffineChannels a = NominalAffine(*ac_, x);
  last_.d_hat = DisturbanceEstimate(state_);
  ChannelVector rhs;
  for (int i = 0; i < kNdiChannels; ++i) {
    const double xi = x[kChannelState[i]];
    rhs[i] = last_.xdot_d[i] - o.k_a[i] * (xi - state_.x_a[i]) - last_.d_hat[i] - a.f[i] -
             o.k_b[i] * (state_.x_a[i] - last_.x_d[i]);
  }
  const double g00 = a.g(kChannelU, kElevator), g01 = a.g(kChannelU, kThrottle);
  const double g10 = a.g(kChannelQ, kElevator), g11 = a.g(kChannelQ, kThrottle);
  const double det = g00 * g11 - g01 * g10;
  const double scale = std::hypot(g00, g01) * std::hypot(g10, g11);
  last_.g_condition = scale > 0.0 ? std::abs(det) / scale : 0.0;
  if (!(last_.g_condition >= o.singular_tolerance) || !std::isfinite(det)) {
    std::ostringstream why;
    why << "control matrix g(x) of Eq. 31 singular: |det g| / (|g_u| |g_q|) = "
        << last_.g_condition << " < " << o.singular_tolerance;
    failure_ = why.str();
    return false;
  }
  const double r0 = rhs[kChannelU], r1 = rhs[kChannelQ];
  ControlVector cmd((g11 * r0 - g01 * r1) / det, (g00 * r1 - g10 * r0) / det);
  if (!cmd.allFinite()) {
    failure_ = "Eq. 31 gave a non-finite control";
    return false;
  }
  cmd[kElevator] = std::clamp(cmd[kElevator], ac_->limits.elevator_min_rad,
                              ac_->limits.elevator_max_rad);
  cmd[kThrottle] =
      std::clamp(cmd[kThrottle], ac_->limits.throttle_min, ac_->limits.throttle_max);
  *u = cmd;
  return true;
}

AdaptiveState AnNdiController::Rates(const StateVector& x, const ControlVector& u,
                                     const AdaptiveState& s) const {
  const AnNdiOptions& o = options_;
  const StateVector f = LongitudinalDerivative<double>(*ac_, ac_->aero, x, u);
  const ChannelVector d_hat = DisturbanceEstimate(s);
  AdaptiveState ds;
  for (int i = 0; i < kNdiChannels; ++i) {
    const double xi = x[kChannelState[i]];
    const double e_a = xi - s.x_a[i];
    ds.x_a[i] = f[kChannelState[i]] + d_hat[i] + o.k_a[i] * e_a;
    if (o.adapt) {
      ds.w.col(i) = (o.gamma * o.p[i] * e_a) * last_.phi - (o.gamma * o.sigma) * s.w.col(i);
    } else {
      ds.w.col(i).setZero();
    }
  }
  return ds;
}

}  // namespace icestab
