// SPDX-License-Identifier: GPL-3.0-or-later
#include "icestab/sim/ltv_mpc_loop.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

#include "icestab/sim/record_limits.hpp"
#include "icestab/sim/rk4.hpp"
#include "loop_skeleton.hpp"
#include "plant_runtime.hpp"

namespace icestab {
namespace {

// Closed-loop state: [h, w, q, θ, u, x_ground, δe, δt, δe_act, δt_act]: the commanded controls
// (ramping at the held μ) and the actuator positions (constant without actuators).
constexpr int kNy = 10;
constexpr int kDe = 6, kEa = 8;
using Y = Eigen::Matrix<double, kNy, 1>;

}  // namespace

int MpcSampleSteps(double sample_s, double dt_s) {
  if (!(sample_s > 0.0) || !(dt_s > 0.0)) return 0;
  const double ratio = sample_s / dt_s;
  if (!std::isfinite(ratio) || ratio > 1e9) return 0;
  const long steps = std::lround(ratio);
  return steps >= 1 && std::abs(ratio - static_cast<double>(steps)) <= 1e-9 * ratio
             ? static_cast<int>(steps)
             : 0;
}

std::string MpcSamplePeriodProblem(double sample_s, double dt_s) {
  if (MpcSampleSteps(sample_s, dt_s) > 0) return "";
  std::ostringstream m;
  m << "sample_s must be a whole number >= 1 of simulation steps (given " << sample_s
    << " s at dt = " << dt_s << " s)";
  return m.str();
}

ClosedLoopResult SimulateLtvMpc(const PlantInstance& plant_instance, const DesignModel& design,
                                const FullState& x0, const ControlVector& u0,
                                LtvMpcController* ctl, const ClosedLoopOptions& o) {
  ClosedLoopResult result;
  ClosedLoopSummary& sum = result.summary;
  std::string problem = detail::ValidatePlantRun(o, plant_instance);
  const double dt = o.simulation.dt_s;
  if (problem.empty()) problem = MpcSamplePeriodProblem(ctl->period(), dt);
  const int sample_steps = MpcSampleSteps(ctl->period(), dt);
  if (!problem.empty()) {
    sum.status = FlightStatus::kBadInput;
    sum.message = problem;
    return result;
  }
  const int n_steps = o.simulation.steps();
  if (o.record_time_series) {
    result.samples.reserve(ReservedRecords(static_cast<std::size_t>(n_steps) + 1));
  }

  detail::PlantRuntime plant(*plant_instance.aircraft, *plant_instance.icing, plant_instance.spec,
                             plant_instance.trim_altitude_m, plant_instance.trim_airspeed_mps, dt);
  const detail::ControlLimits lim(*plant_instance.aircraft);
  Y y;
  y.head<kNumStates + 1>() = x0;
  y[kDe] = u0[kElevator];
  y[kDe + 1] = u0[kThrottle];
  y[kEa] = u0[kElevator];
  y[kEa + 1] = u0[kThrottle];
  Eigen::Vector2d mu = Eigen::Vector2d::Zero();  // held over the sample

  auto commanded = [&](const Y& yy) {
    return ControlVector(lim.Clamp(0, yy[kDe]), lim.Clamp(1, yy[kDe + 1]));
  };
  auto applied = [&](const Y& yy) {
    ControlVector u = commanded(yy);
    for (int j = 0; j < kNumControls; ++j) {
      if (plant.has_actuator(j)) u[j] = yy[kEa + j];
    }
    return u;
  };
  auto actuator_rates = [&](const Y& yy) {
    const ControlVector cmd = commanded(yy);
    ControlVector r;
    for (int j = 0; j < kNumControls; ++j) r[j] = plant.ActuatorRate(j, cmd[j], yy[kEa + j]);
    return r;
  };
  // The servo's signals at (t, y): measured state and derivative, references.
  auto signals = [&](double t, const Y& yy) {
    ServoSignals s;
    const StateVector x = yy.head<kNumStates>();
    s.x = plant.MeasuredState(x);
    s.xdot = plant.MeasuredRate(plant.Derivative(t, x, applied(yy)));
    s.h_ref = o.h_ref_m;
    s.u_ref = o.u_ref_mps;
    s.actuator_rate = actuator_rates(yy);
    return s;
  };
  auto derivative = [&](double tau, const Y& yy) {
    const StateVector x = yy.head<kNumStates>();
    Y dy;
    dy.head<kNumStates>() = plant.Derivative(tau, x, applied(yy));
    dy[kGroundDistance] = GroundSpeed(x);
    for (int j = 0; j < kNumControls; ++j) {
      // Anti-windup at the aircraft's limits (the MPC plans within them; rounding aside).
      const double v = yy[kDe + j];
      const bool out = (v >= lim.hi[j] && mu[j] > 0.0) || (v <= lim.lo[j] && mu[j] < 0.0);
      dy[kDe + j] = out ? 0.0 : mu[j];
    }
    dy.segment<kNumControls>(kEa) = actuator_rates(yy);
    return dy;
  };
  auto record = [&](double t) {
    if (!o.record_time_series) return;
    ClosedLoopSample s;
    const ControlVector cmd = commanded(y);
    s.base = MakeSample(t, y.head<kNumStates + 1>(), applied(y), plant.icing().Fraction(t));
    s.delta_e_cmd = cmd[kElevator];
    s.delta_t_cmd = cmd[kThrottle];
    s.u_gust = plant.gust().u_mps;
    s.w_gust = plant.gust().w_mps;
    s.ice_believed = design.Fraction(t);
    s.mu_e = mu[0];
    s.mu_t = mu[1];
    s.lambda = ctl->lambda();
    s.sat_e = lim.AtLimit(0, y[kDe]);
    s.sat_t = lim.AtLimit(1, y[kDe + 1]);
    result.samples.push_back(s);
  };
  // The design model at the state, the time and the commanded controls (the actuator
  // positions when it models them), as ARS-LQR's redesign.
  auto redesign = [&](double t) {
    Linearization lin;
    Linearize(design.aircraft(), design.At(t), y.head<kNumStates>(),
              design.spec().actuators ? applied(y) : commanded(y), &lin);
    const bool ok = ctl->Redesign(lin.A, lin.B);
    ++sum.n_redesigns;
    if (ok) {
      sum.max_riccati_rel_residual =
          std::max(sum.max_riccati_rel_residual, ctl->dare().relative_residual);
      sum.lambda_min = std::min(sum.lambda_min, ctl->lambda());
      sum.lambda_max = std::max(sum.lambda_max, ctl->lambda());
    } else {
      ++sum.mpc_redesign_failures;
    }
    return ok;
  };
  double iterations_total = 0.0;
  auto sample = [&](double t) {
    const MpcMove& m = ctl->Move(ctl->AugmentedState(signals(t, y)), commanded(y));
    mu = m.mu;
    ++sum.mpc_qp_solves;
    iterations_total += m.qp_iterations;
    sum.mpc_max_iterations = std::max(sum.mpc_max_iterations, m.qp_iterations);
    if (m.source != MpcMoveSource::kQp) ++sum.mpc_qp_failures;
  };
  // The fewest RK4 sub-steps keeping |λ|·h within the bound for the actuator lags (the
  // servo's fast poles are not in the integrated field: μ is held).
  int substeps = 1;
  if (o.rk4_max_eig_step > 0.0) {
    double fastest = 0.0;
    for (int j = 0; j < kNumControls; ++j) {
      if (plant.has_actuator(j)) fastest = std::max(fastest, 1.0 / plant.actuator_tau(j));
    }
    substeps = static_cast<int>(std::clamp(std::ceil(fastest * dt / o.rk4_max_eig_step), 1.0,
                                           static_cast<double>(o.max_substeps)));
  }
  sum.max_substeps_used = substeps;

  sum.lambda_min = std::numeric_limits<double>::infinity();
  sum.lambda_max = -std::numeric_limits<double>::infinity();
  if (!redesign(0.0)) {
    sum.lambda_min = sum.lambda_max = 0.0;
    sum.status = FlightStatus::kRiccatiFailed;
    sum.message = detail::StopMessage(0.0, ctl->failure());
    return result;
  }
  detail::LoopSkeleton skeleton(*plant_instance.aircraft, o, x0.head<kNumStates>(), u0, &sum);
  if (o.optimal_bound) skeleton.RecordChargedControls(&result.charged_controls);
  auto before = [&](int k, double t) {
    if (k > 0) plant.NextStep();
    // A failed redesign keeps the previous model (counted); the run goes on.
    if (k > 0 && k % o.steps == 0) redesign(t);
    if (k % sample_steps == 0) sample(t);
    record(t);
    return true;
  };
  auto advance = [&](double t) {
    const double h = dt / substeps;
    for (int j = 0; j < substeps; ++j) Rk4Step(derivative, t + j * h, h, &y);
    for (int j = 0; j < kNumControls; ++j) {
      y[kDe + j] = lim.Clamp(j, y[kDe + j]);
      y[kEa + j] = lim.Clamp(j, y[kEa + j]);
    }
  };
  auto after = [&](double t_next) {
    const ServoSignals s = signals(t_next, y);
    sum.cost_lqr += dt * ctl->LqrRunningCost(s, mu);
    const StateVector x = y.head<kNumStates>();
    return detail::StepEnd{x, applied(y), ClimbRate(x)};
  };
  auto state = [&]() -> FullState { return y.head<kNumStates + 1>(); };
  const double t_end = skeleton.Run(before, advance, state, [](double) {}, after);
  // The final sample (the state reached, with the move last in force).
  if (y.allFinite()) record(t_end);
  skeleton.Finish(t_end);
  sum.mpc_mean_iterations = sum.mpc_qp_solves > 0 ? iterations_total / sum.mpc_qp_solves : 0.0;
  if (sum.status == FlightStatus::kOk && (sum.mpc_qp_failures > 0 || sum.mpc_redesign_failures > 0)) {
    sum.status = FlightStatus::kMpcFallback;
    sum.message += "; " + std::to_string(sum.mpc_qp_failures) + " of " +
                   std::to_string(sum.mpc_qp_solves) +
                   " QPs failed (fallback: the clipped discrete LQR move), " +
                   std::to_string(sum.mpc_redesign_failures) +
                   " redesigns failed (previous model kept)";
  }
  return result;
}

}  // namespace icestab
