// SPDX-License-Identifier: GPL-3.0-or-later
#pragma once
/// @file The controller-comparison metrics of a run (docs/controller.md, "Comparison
/// metrics"), the same for every controller, accumulated step by step from the values after
/// each step (the convention of J). Header-only, no allocation.

#include <algorithm>
#include <cmath>
#include <numbers>

#include "icestab/model/dynamics.hpp"

namespace icestab {

struct ComparisonMetrics {
  double iae_h = 0.0;            ///< Σ dt·|h − h_ref| (m·s)
  double iae_u = 0.0;            ///< Σ dt·|u − u_ref| (m)
  double effort_e = 0.0;         ///< ∫δė² dt ≈ Σ (Δδe)²/dt (rad²/s)
  double effort_t = 0.0;         ///< ∫δṫ² dt ≈ Σ (Δδt)²/dt (1/s)
  int q_sign_changes = 0;        ///< sign changes of q outside |q| ≤ q_deadband
  double tv_e = 0.0;             ///< total variation Σ|Δδe| (rad)
  double tv_t = 0.0;             ///< total variation Σ|Δδt|
  double max_alpha_dev_deg = 0.0;  ///< max |α − α_trim| (deg)
};

/// Accumulates ComparisonMetrics. Start() with the initial values, then Step() after each step.
class MetricsAccumulator {
 public:
  /// @param q_deadband_rad_s pitch-rate values within ±this do not count as a sign (default
  /// 1e-4 rad/s ≈ 0.006 °/s: below it q is trim-level noise).
  MetricsAccumulator(double alpha_trim_rad, double h_ref_m, double u_ref_mps,
                     double q_deadband_rad_s = 1e-4)
      : alpha_trim_(alpha_trim_rad), h_ref_(h_ref_m), u_ref_(u_ref_mps), deadband_(q_deadband_rad_s) {}

  void Start(const StateVector& x, const ControlVector& u) {
    prev_u_ = u;
    q_sign_ = 0;
    Sign(x[kQ]);
    AlphaDev(x);
  }

  void Step(double dt, const StateVector& x, const ControlVector& u) {
    m_.iae_h += dt * std::abs(x[kH] - h_ref_);
    m_.iae_u += dt * std::abs(x[kU] - u_ref_);
    const double de = u[kElevator] - prev_u_[kElevator];
    const double dth = u[kThrottle] - prev_u_[kThrottle];
    m_.effort_e += de * de / dt;
    m_.effort_t += dth * dth / dt;
    m_.tv_e += std::abs(de);
    m_.tv_t += std::abs(dth);
    prev_u_ = u;
    Sign(x[kQ]);
    AlphaDev(x);
  }

  const ComparisonMetrics& metrics() const { return m_; }

 private:
  void Sign(double q) {
    if (std::abs(q) <= deadband_) return;
    const int s = q > 0.0 ? 1 : -1;
    if (q_sign_ != 0 && s != q_sign_) ++m_.q_sign_changes;
    q_sign_ = s;
  }
  void AlphaDev(const StateVector& x) {
    m_.max_alpha_dev_deg = std::max(
        m_.max_alpha_dev_deg, std::abs(AngleOfAttack(x) - alpha_trim_) * 180.0 / std::numbers::pi);
  }

  double alpha_trim_, h_ref_, u_ref_, deadband_;
  ComparisonMetrics m_;
  ControlVector prev_u_ = ControlVector::Zero();
  int q_sign_ = 0;
};

}  // namespace icestab
