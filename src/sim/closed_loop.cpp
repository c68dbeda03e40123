// SPDX-License-Identifier: GPL-3.0-or-later
#include "icestab/sim/closed_loop.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include <Eigen/Eigenvalues>

#include "icestab/sim/rk4.hpp"
#include "loop_skeleton.hpp"

namespace icestab {
namespace {

// Closed-loop state: [h, w, q, θ, u, x_ground, δe, δt, w_cmd, q_cmd].
constexpr int kNy = 10;
constexpr int kDe = 6, kDt = 7, kWcmd = 8, kQcmd = 9;
using Y = Eigen::Matrix<double, kNy, 1>;

ControlVector Clamp(const Y& y, const detail::ControlLimits& l) {
  return ControlVector(l.Clamp(0, y[kDe]), l.Clamp(1, y[kDt]));
}

// Anti-windup: at or beyond a limit the outward rate is zero.
void AntiWindup(const Y& y, const detail::ControlLimits& l, ControlVector* rate) {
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

// The coupled closed loop at a frozen time: central differences of the closed-loop field f
// over every state but the ground distance; states with an identically zero rate dropped (each
// only adds an exact zero eigenvalue). Returns the abscissa (NaN when the QR fails).
template <typename Field>
double CoupledSpectrum(const Y& y, Field&& field, CoupledEigenvalues* eig) {
  constexpr int kIdx[9] = {kH, kW, kQ, kTheta, kU, kDe, kDt, kWcmd, kQcmd};
  Eigen::Matrix<double, 9, 9> J;
  for (int j = 0; j < 9; ++j) {
    const double step = 1e-6 * std::max(1.0, std::abs(y[kIdx[j]]));
    Y yp = y, ym = y;
    yp[kIdx[j]] += step;
    ym[kIdx[j]] -= step;
    const Y fp = field(yp), fm = field(ym);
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
    case ClosedLoopStatus::kBadInput: return "bad_input";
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
  ClosedLoopResult result;
  ClosedLoopSummary& sum = result.summary;
  if (std::string problem = o.Validate(); !problem.empty()) {
    sum.status = ClosedLoopStatus::kBadInput;
    sum.message = problem;
    return result;
  }
  const int n_steps = o.simulation.steps();
  const double dt = o.simulation.dt_s;
  const int loops = controller->loops();
  if (o.record_time_series) result.samples.reserve(static_cast<std::size_t>(n_steps) + 1);
  if (o.record_frozen) {
    result.frozen.reserve(static_cast<std::size_t>((n_steps / o.steps + 1) * loops));
  }
  const detail::ControlLimits lim(ac);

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
    s.sat_e = lim.AtLimit(0, y[kDe]);
    s.sat_t = lim.AtLimit(1, y[kDt]);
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

  auto redesign = [&](double t) {
    const ControlVector u = Clamp(y, lim);
    Linearization lin;
    Linearize(ac, icing.At(t), y.head<kNumStates>(), u, &lin);
    const bool ok = controller->Redesign(lin.A, lin.B);
    ++sum.n_redesigns;
    CoupledEigenvalues coupled_eig;
    double coupled = std::numeric_limits<double>::quiet_NaN();
    if (ok && o.coupled_spectrum) {
      coupled = CoupledSpectrum(y, [&](const Y& yy) { return derivative(t, yy, nullptr); },
                                &coupled_eig);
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

  if (!redesign(0.0)) {
    sum.status = ClosedLoopStatus::kRiccatiFailed;
    sum.message = detail::StopMessage(0.0, controller->failure());
    sum.t_end_s = 0.0;
    return result;
  }
  ServoRates rates;
  derivative(0.0, y, &rates);
  record_sample(0.0, rates);
  detail::LoopSkeleton loop(ac, o, y.head<kNumStates>(), u0, &sum);
  auto before = [&](int k, double t) {
    if (k > 0 && k % o.steps == 0 && !redesign(t)) {
      loop.Stop(ClosedLoopStatus::kRiccatiFailed, t, controller->failure());
      return false;
    }
    return true;
  };
  auto advance = [&](double t) {
    ServoRates r0;
    auto f = [&](double tau, const Y& yy) { return derivative(tau, yy, nullptr); };
    if (o.update == ControlUpdate::kDiscrete) derivative(t, y, &r0);
    const double h = dt / substeps;
    for (int j = 0; j < substeps; ++j) Rk4Step(f, t + j * h, h, &y);
    if (o.update == ControlUpdate::kDiscrete) {
      y[kDe] += dt * r0.control_rate[0];
      y[kDt] += dt * r0.control_rate[1];
    }
    y[kDe] = lim.Clamp(0, y[kDe]);
    y[kDt] = lim.Clamp(1, y[kDt]);
  };
  auto state = [&]() -> FullState { return y.head<kNumStates + 1>(); };
  auto on_envelope_stop = [&](double t_next) {
    if (y.allFinite()) record_sample(t_next, rates);
  };
  auto after = [&](double t_next) {
    const Y dy = derivative(t_next, y, &rates);
    record_sample(t_next, rates);
    // Running costs and errors at the end of the step.
    sum.cost_lqr += dt * controller->LqrRunningCost(Signals(y, dy.head<kNumStates>(), o), rates);
    return detail::StepEnd{y.head<kNumStates>(), Clamp(y, lim), dy[kH]};
  };
  loop.Finish(loop.Run(before, advance, state, on_envelope_stop, after));
  if (sum.n_redesigns == 0 || !std::isfinite(sum.lambda_min)) {
    sum.lambda_min = sum.lambda_max = 0.0;
  }
  return result;
}

}  // namespace icestab
