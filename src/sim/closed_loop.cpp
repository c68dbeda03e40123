// SPDX-License-Identifier: GPL-3.0-or-later
#include "icestab/sim/closed_loop.hpp"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <limits>
#include <sstream>

#include <Eigen/Eigenvalues>

#include "icestab/sim/rk4.hpp"
#include "run_bookkeeping.hpp"

namespace icestab {
namespace {

// Closed-loop state: [h, w, q, θ, u, x_ground, δe, δt, w_cmd, q_cmd].
constexpr int kNy = 10;
constexpr int kDe = 6, kDt = 7, kWcmd = 8, kQcmd = 9;
using Y = Eigen::Matrix<double, kNy, 1>;

struct Limits {
  double lo[2];
  double hi[2];
};

ControlVector Clamp(const Y& y, const Limits& l) {
  return ControlVector(std::clamp(y[kDe], l.lo[0], l.hi[0]), std::clamp(y[kDt], l.lo[1], l.hi[1]));
}

// Anti-windup: at or beyond a limit the outward rate is zero.
void AntiWindup(const Y& y, const Limits& l, ControlVector* rate) {
  for (int j = 0; j < 2; ++j) {
    const double v = y[kDe + j];
    if ((v >= l.hi[j] && (*rate)[j] > 0.0) || (v <= l.lo[j] && (*rate)[j] < 0.0)) (*rate)[j] = 0.0;
  }
}

ServoSignals Signals(const Y& y, const StateVector& f, const ClosedLoopOptions& o) {
  ServoSignals s;
  s.x = y.head<kNumStates>();
  s.xdot = f;
  s.h_ref = o.h_ref_m;
  s.u_ref = o.u_ref_mps;
  s.w_cmd = y[kWcmd];
  s.q_cmd = y[kQcmd];
  return s;
}

}  // namespace

std::string_view ToString(ControlUpdate u) {
  return u == ControlUpdate::kContinuous ? "continuous" : "discrete";
}

std::string_view ToString(ClosedLoopStatus s) {
  switch (s) {
    case ClosedLoopStatus::kOk: return "ok";
    case ClosedLoopStatus::kDiverged: return "diverged";
    case ClosedLoopStatus::kStalled: return "stalled";
    case ClosedLoopStatus::kRiccatiFailed: return "riccati_failed";
    case ClosedLoopStatus::kSaturated: return "saturated";
    case ClosedLoopStatus::kNdiSingular: return "ndi_singular";
  }
  return "?";
}

std::string ClosedLoopOptions::Validate() const {
  if (std::string p = simulation.Validate(); !p.empty()) return p;
  if (steps < 1) return "steps (N) must be >= 1";
  if (!std::isfinite(h_ref_m) || !std::isfinite(u_ref_mps)) return "references must be finite";
  if (!(saturation_limit_s > 0.0)) return "saturation limit must be > 0 s";
  if (!(rk4_max_eig_step >= 0.0)) return "rk4_max_eig_step must be >= 0";
  if (max_substeps < 1) return "max_substeps must be >= 1";
  if (!(settle_h_m > 0.0) || !(settle_u_mps > 0.0)) return "settling bands must be > 0";
  return {};
}

ClosedLoopResult SimulateArsLqr(const Aircraft& ac, const IcingModel& icing, const FullState& x0,
                                const ControlVector& u0, ArsLqrController* controller,
                                const ClosedLoopOptions& o) {
  assert(o.Validate().empty());
  ClosedLoopResult result;
  ClosedLoopSummary& sum = result.summary;
  const int n_steps = o.simulation.steps();
  const double dt = o.simulation.dt_s;
  const int loops = controller->loops();
  if (o.record_time_series) result.samples.reserve(static_cast<std::size_t>(n_steps) + 1);
  if (o.record_frozen) {
    result.frozen.reserve(static_cast<std::size_t>((n_steps / o.steps + 1) * loops));
  }
  const Limits lim{{ac.limits.elevator_min_rad, ac.limits.throttle_min},
                   {ac.limits.elevator_max_rad, ac.limits.throttle_max}};

  Y y;
  y.head<kNumStates + 1>() = x0;
  y[kDe] = u0[kElevator];
  y[kDt] = u0[kThrottle];
  y[kWcmd] = x0[kW];
  y[kQcmd] = x0[kQ];

  auto derivative = [&](double tau, const Y& yy, ServoRates* rates_out) {
    const ControlVector u = Clamp(yy, lim);
    const StateVector x = yy.head<kNumStates>();
    const StateVector f = LongitudinalDerivative<double>(ac, icing.At(tau), x, u);
    ServoRates r = controller->Rate(Signals(yy, f, o));
    AntiWindup(yy, lim, &r.control_rate);
    if (rates_out != nullptr) *rates_out = r;
    Y dy;
    dy.head<kNumStates>() = f;
    dy[kGroundDistance] = GroundSpeed(x);
    if (o.update == ControlUpdate::kContinuous) {
      dy[kDe] = r.control_rate[0];
      dy[kDt] = r.control_rate[1];
    } else {
      dy[kDe] = 0.0;
      dy[kDt] = 0.0;
    }
    dy[kWcmd] = r.w_cmd_rate;
    dy[kQcmd] = r.q_cmd_rate;
    return dy;
  };

  sum.lambda_min = std::numeric_limits<double>::infinity();
  sum.lambda_max = -std::numeric_limits<double>::infinity();
  sum.max_cl_abscissa = -std::numeric_limits<double>::infinity();
  sum.min_certificate_margin = std::numeric_limits<double>::infinity();
  sum.max_climb_rate_mps = -std::numeric_limits<double>::infinity();

  auto record_sample = [&](double t, const ServoRates& r) {
    if (!o.record_time_series) return;
    const FullState xs = y.head<kNumStates + 1>();
    ClosedLoopSample s;
    s.base = MakeSample(t, xs, Clamp(y, lim), icing.Fraction(t));
    s.mu_e = r.control_rate[0];
    s.mu_t = r.control_rate[1];
    s.lambda = controller->design(0).lambda;
    s.sat_e = y[kDe] <= lim.lo[0] || y[kDe] >= lim.hi[0];
    s.sat_t = y[kDt] <= lim.lo[1] || y[kDt] >= lim.hi[1];
    s.w_cmd = y[kWcmd];
    s.q_cmd = y[kQcmd];
    result.samples.push_back(s);
  };

  int substeps = 1;
  auto choose_substeps = [&]() {
    substeps = 1;
    if (o.rk4_max_eig_step <= 0.0) return;
    double max_abs = 0.0;
    for (int l = 0; l < loops; ++l) {
      const LoopDesign& d = controller->design(l);
      for (int i = 0; i < d.eig_closed.size(); ++i) max_abs = std::max(max_abs, std::abs(d.eig_closed[i]));
    }
    const double needed = std::ceil(max_abs * dt / o.rk4_max_eig_step);
    substeps = static_cast<int>(std::clamp(needed, 1.0, static_cast<double>(o.max_substeps)));
    sum.max_substeps_used = std::max(sum.max_substeps_used, substeps);
  };

  // The coupled closed loop at t: central differences of the closed-loop field over every state
  // but the ground distance, icing frozen at t; states with an identically zero rate dropped.
  auto coupled_spectrum = [&](double t, CoupledEigenvalues* eig) {
    constexpr int kIdx[9] = {kH, kW, kQ, kTheta, kU, kDe, kDt, kWcmd, kQcmd};
    Eigen::Matrix<double, 9, 9> J;
    for (int j = 0; j < 9; ++j) {
      const double step = 1e-6 * std::max(1.0, std::abs(y[kIdx[j]]));
      Y yp = y, ym = y;
      yp[kIdx[j]] += step;
      ym[kIdx[j]] -= step;
      const Y fp = derivative(t, yp, nullptr), fm = derivative(t, ym, nullptr);
      for (int i = 0; i < 9; ++i) J(i, j) = (fp[kIdx[i]] - fm[kIdx[i]]) / (2.0 * step);
    }
    int keep[9], n = 0;
    for (int i = 0; i < 9; ++i) {
      if (J.row(i).cwiseAbs().maxCoeff() > 0.0) keep[n++] = i;
    }
    Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, 9, 9> Jr(n, n);
    for (int a = 0; a < n; ++a) {
      for (int b = 0; b < n; ++b) Jr(a, b) = J(keep[a], keep[b]);
    }
    Eigen::EigenSolver<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, 9, 9>> es(Jr, false);
    if (es.info() != Eigen::Success) {
      eig->resize(0);
      return std::numeric_limits<double>::quiet_NaN();
    }
    *eig = es.eigenvalues();
    double abscissa = -std::numeric_limits<double>::infinity();
    for (int i = 0; i < n; ++i) abscissa = std::max(abscissa, (*eig)[i].real());
    return abscissa;
  };

  auto redesign = [&](double t) {
    const ControlVector u = Clamp(y, lim);
    Linearization lin;
    Linearize(ac, icing.At(t), y.head<kNumStates>(), u, &lin);
    const bool ok = controller->Redesign(lin.A, lin.B);
    ++sum.n_redesigns;
    CoupledEigenvalues coupled_eig;
    double coupled = std::numeric_limits<double>::quiet_NaN();
    if (ok && o.coupled_spectrum) {
      coupled = coupled_spectrum(t, &coupled_eig);
      sum.max_coupled_abscissa = std::isnan(sum.max_coupled_abscissa)
                                     ? coupled
                                     : std::max(sum.max_coupled_abscissa, coupled);
    }
    for (int l = 0; l < loops; ++l) {
      const LoopDesign& d = controller->design(l);
      if (o.record_frozen) result.frozen.push_back(FrozenRecord{t, l, d, coupled, coupled_eig});
      // Ill-conditioned designs are used (their closed loop is certified from K): count them.
      if (d.care_status != CareStatus::kOk && d.care_status != CareStatus::kIllConditioned) {
        continue;
      }
      sum.lambda_min = std::min(sum.lambda_min, d.lambda);
      sum.lambda_max = std::max(sum.lambda_max, d.lambda);
      sum.max_cl_abscissa = std::max(sum.max_cl_abscissa, d.closed_abscissa);
      sum.min_certificate_margin = std::min(sum.min_certificate_margin, d.certificate_margin);
      sum.max_riccati_rel_residual = std::max(sum.max_riccati_rel_residual, d.care_residual);
    }
    choose_substeps();
    return ok;
  };

  auto stop = [&](ClosedLoopStatus status, double t, const std::string& why) {
    sum.status = status;
    std::ostringstream msg;
    msg << "at t = " << t << " s: " << why;
    sum.message = msg.str();
  };

  if (!redesign(0.0)) {
    stop(ClosedLoopStatus::kRiccatiFailed, 0.0, controller->failure());
    sum.t_end_s = 0.0;
    return result;
  }
  ServoRates rates;
  derivative(0.0, y, &rates);
  record_sample(0.0, rates);
  detail::RunBookkeeping book(ac, o, y.head<kNumStates>(), u0, &sum);
  sum.status = ClosedLoopStatus::kOk;
  sum.message = "completed " + std::to_string(n_steps) + " steps";
  double t = 0.0;
  for (int k = 0; k < n_steps; ++k) {
    t = k * dt;
    if (k > 0 && k % o.steps == 0 && !redesign(t)) {
      stop(ClosedLoopStatus::kRiccatiFailed, t, controller->failure());
      break;
    }
    ServoRates r0;
    auto f = [&](double tau, const Y& yy) { return derivative(tau, yy, nullptr); };
    if (o.update == ControlUpdate::kDiscrete) derivative(t, y, &r0);
    const double h = dt / substeps;
    for (int j = 0; j < substeps; ++j) Rk4Step(f, t + j * h, h, &y);
    if (o.update == ControlUpdate::kDiscrete) {
      y[kDe] += dt * r0.control_rate[0];
      y[kDt] += dt * r0.control_rate[1];
    }
    y[kDe] = std::clamp(y[kDe], lim.lo[0], lim.hi[0]);
    y[kDt] = std::clamp(y[kDt], lim.lo[1], lim.hi[1]);
    const double t_next = (k + 1) * dt;

    std::string why;
    const FullState xs = y.head<kNumStates + 1>();
    const RunStatus env = CheckEnvelope(xs, o.simulation, &why);
    if (env != RunStatus::kOk) {
      stop(env == RunStatus::kStalled ? ClosedLoopStatus::kStalled : ClosedLoopStatus::kDiverged,
           t_next, why);
      t = t_next;
      if (y.allFinite()) record_sample(t_next, rates);
      break;
    }
    const Y dy = derivative(t_next, y, &rates);
    record_sample(t_next, rates);

    // Running costs and errors at the end of the step.
    sum.cost_lqr += dt * controller->LqrRunningCost(
                             Signals(y, dy.head<kNumStates>(), o), rates);
    const char* saturated = book.Step(dt, t_next, y.head<kNumStates>(), Clamp(y, lim), dy[kH]);
    t = t_next;
    if (saturated != nullptr) {
      stop(ClosedLoopStatus::kSaturated, t_next, saturated);
      break;
    }
  }
  sum.t_end_s = t;
  book.Finish();
  if (sum.n_redesigns == 0 || !std::isfinite(sum.lambda_min)) {
    sum.lambda_min = sum.lambda_max = 0.0;
  }
  return result;
}

}  // namespace icestab
