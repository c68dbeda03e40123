// SPDX-License-Identifier: GPL-3.0-or-later
#pragma once
// What every closed-loop run (ARS-LQR, AN-NDI) counts after each step: J, the tracking errors,
// the climb rate, settling, the comparison metrics and saturation. Private to src/sim.

#include <algorithm>
#include <cmath>
#include <limits>

#include "icestab/sim/closed_loop.hpp"
#include "icestab/sim/metrics.hpp"

namespace icestab::detail {

class RunBookkeeping {
 public:
  RunBookkeeping(const Aircraft& ac, const ClosedLoopOptions& o, const StateVector& x0,
                 const ControlVector& u0, ClosedLoopSummary* sum)
      : o_(o),
        sum_(sum),
        u0_(u0),
        lo_{ac.limits.elevator_min_rad, ac.limits.throttle_min},
        hi_{ac.limits.elevator_max_rad, ac.limits.throttle_max},
        metrics_(std::isnan(o.alpha_trim_rad) ? AngleOfAttack(x0) : o.alpha_trim_rad, o.h_ref_m,
                 o.u_ref_mps) {
    metrics_.Start(x0, u0);
    sum_->max_climb_rate_mps = -std::numeric_limits<double>::infinity();
  }

  /// The values after a step of dt: state x, controls u in force, climb rate ḣ. Returns the
  /// reason to stop the run `saturated`, or nullptr.
  const char* Step(double dt, double t_next, const StateVector& x, const ControlVector& u,
                   double climb_rate) {
    const double eh = x[kH] - o_.h_ref_m;
    const double eu = x[kU] - o_.u_ref_mps;
    const double de = u[kElevator] - u0_[kElevator], dth = u[kThrottle] - u0_[kThrottle];
    sum_->cost_J += dt * (eh * eh + eu * eu + de * de + dth * dth);
    metrics_.Step(dt, x, u);
    sum_->max_abs_h_err_m = std::max(sum_->max_abs_h_err_m, std::abs(eh));
    sum_->max_abs_u_err_mps = std::max(sum_->max_abs_u_err_mps, std::abs(eu));
    sum_->final_h_err_m = eh;
    sum_->final_u_err_mps = eu;
    sum_->max_climb_rate_mps = std::max(sum_->max_climb_rate_mps, climb_rate);
    if (std::abs(eh) > o_.settle_h_m || std::abs(eu) > o_.settle_u_mps) {
      sum_->settling_time_s = t_next;
    }
    bool any = false;
    for (int j = 0; j < 2; ++j) {
      const bool at = u[j] <= lo_[j] || u[j] >= hi_[j];
      saturated_time_[j] = at ? saturated_time_[j] + dt : 0.0;
      any = any || at;
    }
    if (any) ++sum_->saturated_steps;
    if (saturated_time_[0] > o_.saturation_limit_s) {
      return "elevator held at its limit for longer than the saturation limit";
    }
    if (saturated_time_[1] > o_.saturation_limit_s) {
      return "throttle held at its limit for longer than the saturation limit";
    }
    return nullptr;
  }

  /// Writes the metrics into the summary (call once, at the end).
  void Finish() {
    sum_->metrics = metrics_.metrics();
    if (!std::isfinite(sum_->max_climb_rate_mps)) sum_->max_climb_rate_mps = 0.0;
  }

 private:
  const ClosedLoopOptions& o_;
  ClosedLoopSummary* sum_;
  ControlVector u0_;
  double lo_[2], hi_[2];
  double saturated_time_[2] = {0.0, 0.0};
  MetricsAccumulator metrics_;
};

}  // namespace icestab::detail
