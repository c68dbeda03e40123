// SPDX-License-Identifier: GPL-3.0-or-later
#include "icestab/sim/an_ndi_loop.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>

#include "icestab/sim/rk4.hpp"
#include "icestab/sim/record_limits.hpp"
#include "loop_skeleton.hpp"
#include "plant_runtime.hpp"

namespace icestab {
namespace {

// Integrated state: [h, w, q, θ, u, x_ground, x_a (3), Ŵ (12, column-major), δe_act, δt_act].
constexpr int kNa = kNumStates + 1;
constexpr int kAct = kNa + kNdiChannels + kRbfUnits * kNdiChannels;
constexpr int kNy = kAct + kNumControls;
using Y = Eigen::Matrix<double, kNy, 1>;

AdaptiveState Unpack(const Y& y) {
  AdaptiveState s;
  s.x_a = y.segment<kNdiChannels>(kNa);
  s.w = Eigen::Map<const RbfWeights>(y.data() + kNa + kNdiChannels);
  return s;
}

void Pack(const AdaptiveState& s, Y* y) {
  y->segment<kNdiChannels>(kNa) = s.x_a;
  Eigen::Map<RbfWeights>(y->data() + kNa + kNdiChannels) = s.w;
}

// The diagnostic row of a sample: observer errors, the RBF estimate against the icing's true
// disturbance at (x, u), weights, centres and the cascade's commands.
AnNdiDiagnostic Diagnose(const detail::PlantRuntime& plant, const Aircraft& believed, double t,
                         const Y& y, const ControlVector& u, const AnNdiController& ctl) {
  const AdaptiveState st = Unpack(y);
  const StateVector x = y.head<kNumStates>();
  const StateVector f_ice = plant.Derivative(t, x, u);
  const StateVector f_clean = LongitudinalDerivative<double>(believed, believed.aero, x, u);
  AnNdiDiagnostic d;
  d.t = t;
  for (int i = 0; i < kNdiChannels; ++i) {
    const int k = kChannelState[i];
    d.e_a[i] = x[k] - st.x_a[i];
    d.d_true[i] = f_ice[k] - f_clean[k];
    d.weight_norm[i] = st.w.col(i).norm();
  }
  d.d_hat = ctl.DisturbanceEstimate(st);
  d.weights = st.w;
  d.centres = ctl.kmeans().centres();
  d.phi = ctl.last().phi;
  d.theta_cmd = ctl.last().theta_cmd;
  d.q_cmd = ctl.last().q_cmd;
  d.climb_cmd = ctl.last().climb_cmd;
  d.g_condition = ctl.last().g_condition;
  return d;
}

}  // namespace

AnNdiResult SimulateAnNdi(const Aircraft& ac, const IcingModel& icing, const FullState& x0,
                          const ControlVector& u0, const AnNdiOptions& copt,
                          const ClosedLoopOptions& o, int substeps) {
  return SimulateAnNdi(ac, MakePlant(ac, icing, x0.head<kNumStates>()), x0, u0, copt, o,
                       substeps);
}

AnNdiResult SimulateAnNdi(const Aircraft& ac, const PlantInstance& plant_instance,
                          const FullState& x0, const ControlVector& u0, const AnNdiOptions& copt,
                          const ClosedLoopOptions& o, int substeps) {
  AnNdiResult result;
  ClosedLoopResult& loop = result.loop;
  ClosedLoopSummary& sum = loop.summary;
  std::string problem = o.Validate();
  if (problem.empty()) problem = plant_instance.spec.Validate();
  if (problem.empty()) problem = copt.Validate();
  if (problem.empty() && substeps < 1) problem = "substeps must be >= 1";
  if (!problem.empty()) {
    sum.status = FlightStatus::kBadInput;
    sum.message = problem;
    return result;
  }
  const int n_steps = o.simulation.steps();
  const double dt = o.simulation.dt_s;
  if (o.record_time_series) {
    loop.samples.reserve(ReservedRecords(static_cast<std::size_t>(n_steps) + 1));
    result.diagnostics.reserve(ReservedRecords(static_cast<std::size_t>(n_steps) + 1));
  }

  detail::PlantRuntime plant(*plant_instance.aircraft, *plant_instance.icing,
                             plant_instance.spec, plant_instance.trim_altitude_m,
                             plant_instance.trim_airspeed_mps, dt);
  AnNdiController ctl(ac, copt, plant.MeasuredState(x0.head<kNumStates>()));
  Y y = Y::Zero();
  y.head<kNa>() = x0;
  Pack(ctl.state(), &y);
  ControlVector u = u0;  // the commanded controls, held over a step
  y.segment<kNumControls>(kAct) = u0;  // the actuators start at the command
  ControlVector mu = ControlVector::Zero();
  detail::LoopSkeleton skeleton(*plant_instance.aircraft, o, x0.head<kNumStates>(), u0, &sum);
  if (o.optimal_bound) skeleton.RecordChargedControls(&loop.charged_controls);
  const detail::ControlLimits& lim = skeleton.limits;
  // The sampled loop's margins at every sample (analysis.margins, docs/controller.md).
  std::unique_ptr<MarginAnalyzer> margins;
  LoopMargins sample_margins;  // this sample's (kNotRun when off)
  // The controls the aircraft sees: the actuator positions where there are actuators.
  auto applied = [&](const Y& yy) {
    ControlVector a = u;
    for (int j = 0; j < kNumControls; ++j) {
      if (plant.has_actuator(j)) a[j] = yy[kAct + j];
    }
    return a;
  };

  auto record = [&](double t) {
    if (!o.record_time_series) return;
    const FullState xs = y.head<kNa>();
    ClosedLoopSample s;
    s.base = MakeSample(t, xs, applied(y), plant.icing().Fraction(t));
    s.delta_e_cmd = u[kElevator];
    s.delta_t_cmd = u[kThrottle];
    s.u_gust = plant.gust().u_mps;
    s.w_gust = plant.gust().w_mps;
    s.mu_e = mu[0];
    s.mu_t = mu[1];
    s.sat_e = lim.AtLimit(0, u[0]);
    s.sat_t = lim.AtLimit(1, u[1]);
    s.q_cmd = ctl.last().q_cmd;
    loop.samples.push_back(s);
    result.diagnostics.push_back(Diagnose(plant, ac, t, y, applied(y), ctl));
    result.diagnostics.back().margins = sample_margins;
  };

  auto derivative = [&](double tau, const Y& yy) {
    const StateVector x = yy.head<kNumStates>();
    const ControlVector ua = applied(yy);
    Y dy;
    dy.head<kNumStates>() = plant.Derivative(tau, x, ua);
    dy[kGroundDistance] = GroundSpeed(x);
    Pack(ctl.Rates(plant.MeasuredState(x), u, Unpack(yy)), &dy);
    for (int j = 0; j < kNumControls; ++j) dy[kAct + j] = plant.ActuatorRate(j, u[j], yy[kAct + j]);
    return dy;
  };

  std::array<double, kNumControls> tau{};
  if (o.margins) {
    margins = std::make_unique<MarginAnalyzer>();
    constexpr double kInf = std::numeric_limits<double>::infinity();
    sum.min_pm_deg = sum.min_delay_margin_s = sum.min_disk_alpha = kInf;
    sum.min_disk_gm_db = sum.min_disk_pm_deg = kInf;
    sum.max_gm_low_db = -kInf;
    for (int j = 0; j < kNumControls; ++j) tau[j] = plant.actuator_tau(j);
  }
  // The loop of the sample just taken at (t, measured x, the previous controls u_prev).
  auto analyse = [&](double t, const StateVector& x_measured, const ControlVector& u_prev) {
    sample_margins = LoopMargins{};
    AnNdiLawJacobian law;
    Linearization plant_lin, nominal_lin;
    LoopTransfer loop;
    MarginStatus built = MarginStatus::kBadInput;
    if (ctl.LawJacobian(x_measured, ctl.state().x_a, u_prev, o.h_ref_m, o.u_ref_mps, &law)) {
      plant.Linearize(t, y.head<kNumStates>(), applied(y), &plant_lin);
      Linearize(ac, ac.aero, x_measured, u, &nominal_lin);
      built = AnNdiSampledLoop(plant_lin, nominal_lin, law, copt, tau, dt, &loop);
    }
    if (built != MarginStatus::kOk) {
      sample_margins.status = built;
      sample_margins.message = "the sampled loop could not be built (docs/controller.md)";
      ++sum.margin_failures;
      return;
    }
    const LoopMargins& m = margins->ComputeDiscrete(loop, dt);
    sample_margins = m;
    if (m.status != MarginStatus::kOk) {
      ++sum.margin_failures;
      return;
    }
    sum.min_pm_deg = std::min({sum.min_pm_deg, m.e.pm_deg, m.t.pm_deg});
    sum.min_delay_margin_s =
        std::min({sum.min_delay_margin_s, m.e.delay_margin_s, m.t.delay_margin_s});
    sum.min_disk_alpha = std::min(sum.min_disk_alpha, m.disk_alpha);
    sum.min_disk_gm_db = std::min(sum.min_disk_gm_db, m.disk_gm_db);
    sum.min_disk_pm_deg = std::min(sum.min_disk_pm_deg, m.disk_pm_deg);
    sum.max_gm_low_db = std::max({sum.max_gm_low_db, m.e.gm_low_db, m.t.gm_low_db});
  };

  sum.lambda_min = sum.lambda_max = 0.0;
  sum.max_cl_abscissa = 0.0;
  sum.min_certificate_margin = 0.0;
  bool sampled_ok = true;
  auto before = [&](int k, double t) {
    if (k > 0) plant.NextStep();
    ControlVector next;
    const StateVector x_measured = plant.MeasuredState(y.head<kNumStates>());
    if (!ctl.Sample(x_measured, u, o.h_ref_m, o.u_ref_mps, &next)) {
      skeleton.Stop(FlightStatus::kNdiSingular, t, ctl.failure());
      sampled_ok = false;
      return false;
    }
    mu = (next - u) / dt;
    const ControlVector u_prev = u;
    u = next;
    if (margins) analyse(t, x_measured, u_prev);
    record(t);
    return true;
  };
  auto advance = [&](double t) {
    const double h = dt / substeps;
    for (int j = 0; j < substeps; ++j) Rk4Step(derivative, t + j * h, h, &y);
    ctl.state() = Unpack(y);
  };
  auto state = [&]() -> FullState { return y.head<kNa>(); };
  auto after = [&](double) {
    const StateVector x = y.head<kNumStates>();
    const AdaptiveState& st = ctl.state();
    for (int i = 0; i < kNdiChannels; ++i) {
      sum.max_observer_error[i] =
          std::max(sum.max_observer_error[i], std::abs(x[kChannelState[i]] - st.x_a[i]));
      sum.max_weight_norm = std::max(sum.max_weight_norm, st.w.col(i).norm());
    }
    return detail::StepEnd{x, applied(y), ClimbRate(x)};
  };
  const double t_end = skeleton.Run(before, advance, state, [](double) {}, after);
  // The final sample (the state reached, with the controls last in force).
  if (sampled_ok && y.allFinite()) {
    mu.setZero();
    sample_margins = LoopMargins{};
    record(t_end);
  }
  skeleton.Finish(t_end);
  return result;
}

}  // namespace icestab
