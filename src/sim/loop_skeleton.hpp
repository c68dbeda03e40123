// SPDX-License-Identifier: GPL-3.0-or-later
#pragma once
// The skeleton every closed loop (ARS-LQR, AN-NDI) runs in: the control limits, the step loop,
// the envelope check and the stop reasons, and what is counted after each step (J, the
// tracking errors, the climb rate, settling, the comparison metrics and saturation). A
// controller supplies only what happens before a step (redesign, sampling), the step itself,
// and what it records. Private to src/sim.

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

#include "icestab/sim/closed_loop.hpp"
#include "icestab/sim/metrics.hpp"
#include "icestab/sim/open_loop.hpp"
#include "icestab/sim/record_limits.hpp"

namespace icestab::detail {

/// "at t = <t> s: <why>", the one form of every stop message.
inline std::string StopMessage(double t, const std::string& why) {
  std::ostringstream msg;
  msg << "at t = " << t << " s: " << why;
  return msg.str();
}

/// What is wrong with a closed loop's options and plant ("" when they are valid): the one
/// check every loop on a PlantInstance makes before it starts.
inline std::string ValidatePlantRun(const ClosedLoopOptions& o, const PlantInstance& plant) {
  std::string problem = o.Validate();
  if (problem.empty()) problem = plant.spec.Validate();
  if (problem.empty() && (plant.aircraft == nullptr || plant.icing == nullptr)) {
    problem = "no plant aircraft";
  }
  return problem;
}

/// The aircraft's control limits, [δe, δt].
struct ControlLimits {
  explicit ControlLimits(const Aircraft& ac)
      : lo{ac.limits.elevator_min_rad, ac.limits.throttle_min},
        hi{ac.limits.elevator_max_rad, ac.limits.throttle_max} {}
  bool AtLimit(int j, double v) const { return v <= lo[j] || v >= hi[j]; }
  double Clamp(int j, double v) const { return std::clamp(v, lo[j], hi[j]); }
  double lo[2];
  double hi[2];
};

/// What a step ends with, for the bookkeeping: the state, the controls in force, ḣ.
struct StepEnd {
  StateVector x;
  ControlVector u;
  double climb_rate;
};

class LoopSkeleton {
 public:
  LoopSkeleton(const Aircraft& ac, const ClosedLoopOptions& o, const StateVector& x0,
               const ControlVector& u0, ClosedLoopSummary* sum)
      : limits(ac),
        o_(o),
        sum_(sum),
        u0_(u0),
        metrics_(std::isnan(o.alpha_trim_rad) ? AngleOfAttack(x0) : o.alpha_trim_rad, o.h_ref_m,
                 o.u_ref_mps) {
    metrics_.Start(x0, u0);
    sum_->max_climb_rate_mps = -std::numeric_limits<double>::infinity();
    sum_->status = FlightStatus::kOk;
    sum_->message = "completed " + std::to_string(o.simulation.steps()) + " steps";
  }

  void Stop(FlightStatus status, double t, const std::string& why) {
    sum_->status = status;
    sum_->message = StopMessage(t, why);
  }

  /// Runs the steps t_k = k·dt, k = 0 … n−1, and returns the time reached. Per step:
  /// before(k, t_k) → false ends the run (it has called Stop); advance(t_k) integrates the
  /// step; `state()` is checked against the envelope (a failure calls Stop and
  /// on_envelope_stop(t_k+1)); after(t_k+1) returns the StepEnd the run is counted on, which
  /// may end it `saturated`.
  template <typename Before, typename Advance, typename State, typename OnEnvelopeStop,
            typename After>
  double Run(Before&& before, Advance&& advance, State&& state, OnEnvelopeStop&& on_envelope_stop,
             After&& after) {
    const int n_steps = o_.simulation.steps();
    const double dt = o_.simulation.dt_s;
    double t = 0.0;
    for (int k = 0; k < n_steps; ++k) {
      t = k * dt;
      if (!before(k, t)) break;
      advance(t);
      const double t_next = (k + 1) * dt;
      t = t_next;
      std::string why;
      const FlightStatus env = CheckEnvelope(state(), o_.simulation, &why);
      if (env != FlightStatus::kOk) {
        Stop(env == FlightStatus::kStalled ? FlightStatus::kStalled : FlightStatus::kDiverged,
             t_next, why);
        on_envelope_stop(t_next);
        break;
      }
      const StepEnd end = after(t_next);
      if (const char* saturated = Count(dt, t_next, end)) {
        Stop(FlightStatus::kSaturated, t_next, saturated);
        break;
      }
    }
    return t;
  }

  /// Appends the controls of every counted step's end to `charged` (the controls J charges),
  /// reserved here for the run (at most kMaxReservedRecords up front, as the records). Call
  /// before Run().
  void RecordChargedControls(std::vector<ControlVector>* charged) {
    charged_ = charged;
    charged_->reserve(ReservedRecords(static_cast<std::size_t>(o_.simulation.steps())));
  }

  /// Writes the metrics and the time reached into the summary (call once, at the end).
  void Finish(double t_end) {
    sum_->t_end_s = t_end;
    sum_->metrics = metrics_.metrics();
    if (!std::isfinite(sum_->max_climb_rate_mps)) sum_->max_climb_rate_mps = 0.0;
  }

  const ControlLimits limits;

 private:
  // The values after a step of dt. Returns the reason to stop the run `saturated`, or nullptr.
  const char* Count(double dt, double t_next, const StepEnd& e) {
    const double eh = e.x[kH] - o_.h_ref_m;
    const double eu = e.x[kU] - o_.u_ref_mps;
    const double de = e.u[kElevator] - u0_[kElevator], dth = e.u[kThrottle] - u0_[kThrottle];
    sum_->cost_J += dt * (eh * eh + eu * eu + de * de + dth * dth);
    if (charged_ != nullptr) charged_->push_back(e.u);
    metrics_.Step(dt, e.x, e.u);
    sum_->max_abs_h_err_m = std::max(sum_->max_abs_h_err_m, std::abs(eh));
    sum_->max_abs_u_err_mps = std::max(sum_->max_abs_u_err_mps, std::abs(eu));
    sum_->final_h_err_m = eh;
    sum_->final_u_err_mps = eu;
    sum_->max_climb_rate_mps = std::max(sum_->max_climb_rate_mps, e.climb_rate);
    if (std::abs(eh) > o_.settle_h_m || std::abs(eu) > o_.settle_u_mps) {
      sum_->settling_time_s = t_next;
    }
    bool any = false;
    for (int j = 0; j < 2; ++j) {
      const bool at = limits.AtLimit(j, e.u[j]);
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

  const ClosedLoopOptions& o_;
  ClosedLoopSummary* sum_;
  ControlVector u0_;
  double saturated_time_[2] = {0.0, 0.0};
  std::vector<ControlVector>* charged_ = nullptr;
  MetricsAccumulator metrics_;
};

}  // namespace icestab::detail
