// SPDX-License-Identifier: GPL-3.0-or-later
#include "icestab/sim/an_ndi_loop.hpp"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <sstream>

#include "icestab/sim/rk4.hpp"
#include "run_bookkeeping.hpp"

namespace icestab {
namespace {

// Integrated state: [h, w, q, θ, u, x_ground, x_a (3), Ŵ (12, column-major)].
constexpr int kNa = kNumStates + 1;
constexpr int kNy = kNa + kNdiChannels + kRbfUnits * kNdiChannels;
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

}  // namespace

AnNdiResult SimulateAnNdi(const Aircraft& ac, const IcingModel& icing, const FullState& x0,
                          const ControlVector& u0, const AnNdiOptions& copt,
                          const ClosedLoopOptions& o, int substeps) {
  assert(o.Validate().empty() && copt.Validate().empty() && substeps >= 1);
  AnNdiResult result;
  ClosedLoopResult& loop = result.loop;
  ClosedLoopSummary& sum = loop.summary;
  const int n_steps = o.simulation.steps();
  const double dt = o.simulation.dt_s;
  if (o.record_time_series) {
    loop.samples.reserve(static_cast<std::size_t>(n_steps) + 1);
    result.diagnostics.reserve(static_cast<std::size_t>(n_steps) + 1);
  }
  const double lo[2] = {ac.limits.elevator_min_rad, ac.limits.throttle_min};
  const double hi[2] = {ac.limits.elevator_max_rad, ac.limits.throttle_max};

  AnNdiController ctl(ac, copt, x0.head<kNumStates>());
  Y y = Y::Zero();
  y.head<kNa>() = x0;
  Pack(ctl.state(), &y);
  ControlVector u = u0;
  ControlVector mu = ControlVector::Zero();

  auto record = [&](double t) {
    if (!o.record_time_series) return;
    const FullState xs = y.head<kNa>();
    ClosedLoopSample s;
    s.base = MakeSample(t, xs, u, icing.Fraction(t));
    s.mu_e = mu[0];
    s.mu_t = mu[1];
    s.sat_e = u[0] <= lo[0] || u[0] >= hi[0];
    s.sat_t = u[1] <= lo[1] || u[1] >= hi[1];
    s.q_cmd = ctl.last().q_cmd;
    loop.samples.push_back(s);
    const AdaptiveState st = Unpack(y);
    const StateVector x = y.head<kNumStates>();
    const StateVector f_ice = LongitudinalDerivative<double>(ac, icing.At(t), x, u);
    const StateVector f_clean = LongitudinalDerivative<double>(ac, ac.aero, x, u);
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
    result.diagnostics.push_back(d);
  };

  auto stop = [&](ClosedLoopStatus status, double t, const std::string& why) {
    sum.status = status;
    std::ostringstream msg;
    msg << "at t = " << t << " s: " << why;
    sum.message = msg.str();
  };

  auto derivative = [&](double tau, const Y& yy) {
    const StateVector x = yy.head<kNumStates>();
    Y dy;
    dy.head<kNumStates>() = LongitudinalDerivative<double>(ac, icing.At(tau), x, u);
    dy[kGroundDistance] = GroundSpeed(x);
    Pack(ctl.Rates(x, u, Unpack(yy)), &dy);
    return dy;
  };

  detail::RunBookkeeping book(ac, o, x0.head<kNumStates>(), u0, &sum);
  sum.status = ClosedLoopStatus::kOk;
  sum.message = "completed " + std::to_string(n_steps) + " steps";
  sum.lambda_min = sum.lambda_max = 0.0;
  sum.max_cl_abscissa = 0.0;
  sum.min_certificate_margin = 0.0;
  double t = 0.0;
  bool sampled_ok = true;
  for (int k = 0; k < n_steps; ++k) {
    t = k * dt;
    ControlVector next;
    if (!ctl.Sample(y.head<kNumStates>(), u, o.h_ref_m, o.u_ref_mps, &next)) {
      stop(ClosedLoopStatus::kNdiSingular, t, ctl.failure());
      sampled_ok = false;
      break;
    }
    mu = (next - u) / dt;
    u = next;
    record(t);
    const double h = dt / substeps;
    for (int j = 0; j < substeps; ++j) Rk4Step(derivative, t + j * h, h, &y);
    ctl.state() = Unpack(y);
    const double t_next = (k + 1) * dt;
    t = t_next;

    std::string why;
    const FullState xs = y.head<kNa>();
    const RunStatus env = CheckEnvelope(xs, o.simulation, &why);
    if (env != RunStatus::kOk) {
      stop(env == RunStatus::kStalled ? ClosedLoopStatus::kStalled : ClosedLoopStatus::kDiverged,
           t_next, why);
      break;
    }
    const StateVector x = y.head<kNumStates>();
    const AdaptiveState& st = ctl.state();
    for (int i = 0; i < kNdiChannels; ++i) {
      sum.max_observer_error[i] =
          std::max(sum.max_observer_error[i], std::abs(x[kChannelState[i]] - st.x_a[i]));
      sum.max_weight_norm = std::max(sum.max_weight_norm, st.w.col(i).norm());
    }
    if (const char* saturated = book.Step(dt, t_next, x, u, ClimbRate(x))) {
      stop(ClosedLoopStatus::kSaturated, t_next, saturated);
      break;
    }
  }
  // The final sample (the state reached, with the controls last in force).
  if (sampled_ok && y.allFinite()) {
    mu.setZero();
    record(t);
  }
  sum.t_end_s = t;
  book.Finish();
  return result;
}

}  // namespace icestab
