// SPDX-License-Identifier: GPL-3.0-or-later
#include "icestab/sim/closed_loop.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <span>

#include <Eigen/Eigenvalues>

#include "icestab/sim/rk4.hpp"
#include "icestab/sim/record_limits.hpp"
#include "loop_skeleton.hpp"
#include "plant_runtime.hpp"

namespace icestab {
namespace {

// Closed-loop state: [h, w, q, θ, u, x_ground, δe, δt, w_cmd, q_cmd, δe_act, δt_act]: the
// servo's commanded controls δe, δt, the sequential commands and the actuator positions
// (constant without actuators).
constexpr int kNy = 12;
constexpr int kDe = 6, kDt = 7, kWcmd = 8, kQcmd = 9, kEa = 10;
using Y = Eigen::Matrix<double, kNy, 1>;

// The commanded controls, clamped to their limits.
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

// The servo's signals: the measured state and derivative, the references, the commands.
ServoSignals Signals(const Y& y, const StateVector& f, const ControlVector& actuator_rate,
                     const ClosedLoopOptions& o, const detail::PlantRuntime& plant) {
  ServoSignals s;
  s.actuator_rate = actuator_rate;
  s.x = plant.MeasuredState(y.head<kNumStates>());
  s.xdot = plant.MeasuredRate(f);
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
  constexpr int kIdx[11] = {kH, kW, kQ, kTheta, kU, kDe, kDt, kWcmd, kQcmd, kEa, kEa + 1};
  Eigen::Matrix<double, 11, 11> J;
  for (int j = 0; j < 11; ++j) {
    const double step = 1e-6 * std::max(1.0, std::abs(y[kIdx[j]]));
    Y yp = y, ym = y;
    yp[kIdx[j]] += step;
    ym[kIdx[j]] -= step;
    const Y fp = field(yp), fm = field(ym);
    for (int i = 0; i < 11; ++i) J(i, j) = (fp[kIdx[i]] - fm[kIdx[i]]) / (2.0 * step);
  }
  int keep[11], n = 0;
  for (int i = 0; i < 11; ++i) {
    if (J.row(i).cwiseAbs().maxCoeff() > 0.0) keep[n++] = i;
  }
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, 11, 11> Jr(n, n);
  for (int a = 0; a < n; ++a) {
    for (int b = 0; b < n; ++b) Jr(a, b) = J(keep[a], keep[b]);
  }
  Eigen::EigenSolver<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, 11, 11>> es(Jr, false);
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

std::string ClosedLoopOptions::Validate() const {
  if (std::string p = simulation.Validate(); !p.empty()) return p;
  if (steps < 1) return "steps (N) must be >= 1";
  if (!std::isfinite(h_ref_m) || !std::isfinite(u_ref_mps)) return "references must be finite";
  if (!(saturation_limit_s > 0.0)) return "saturation limit must be > 0 s";
  if (!(rk4_max_eig_step >= 0.0)) return "rk4_max_eig_step must be >= 0";
  if (max_substeps < 1) return "max_substeps must be >= 1";
  if (!(settle_h_m > 0.0) || !(settle_u_mps > 0.0)) return "settling bands must be > 0";
  if (ltv) {
    if (std::string p = ltv_options.Validate(); !p.empty()) return p;
  }
  return {};
}

namespace {

// One ARS-LQR run: the closed-loop state, the field it integrates, the redesigns and the
// records. SimulateArsLqr runs it in the loop skeleton.
class ArsLqrRun {
 public:
  ArsLqrRun(const PlantInstance& plant, const DesignModel& design, ArsLqrController* controller,
             const ClosedLoopOptions& o, ClosedLoopResult* result)
      : plant_(*plant.aircraft, *plant.icing, plant.spec, plant.trim_altitude_m,
               plant.trim_airspeed_mps, o.simulation.dt_s),
        design_(design), ctl_(*controller), o_(o), lim_(*plant.aircraft), result_(*result),
        sum_(result->summary),
        margins_(o.margins ? std::make_unique<MarginAnalyzer>() : nullptr),
        // The plant is the design model at every frozen time when the design aircraft is the
        // plant's, the ice exact, and nothing else differs (no actuators or gusts): the true
        // loops are the believed ones without recomputing them.
        plant_is_design_(&design.aircraft() == plant.aircraft &&
                         design.spec().ice == DesignIce::kExact && !plant.spec.actuators.any() &&
                         !plant.spec.turbulence.enabled) {
    for (int j = 0; j < kNumControls; ++j) tau_[j] = plant_.actuator_tau(j);
    if (o.ltv) {
      // The variational state (docs/ltv.md): [h, w, q, θ, u, δe, δt], then the sequential
      // commands and the actuator positions where they exist.
      constexpr int kBase[7] = {kH, kW, kQ, kTheta, kU, kDe, kDt};
      for (int i : kBase) ltv_idx_[n_ltv_++] = i;
      // The sequential commands that the outer loop drives (w_cmd only with outer_uses_w: an
      // undriven state would only add an exact zero eigenvalue, a unit singular value).
      if (controller->options().structure == ServoStructure::kSequential) {
        if (controller->options().outer_uses_w) ltv_idx_[n_ltv_++] = kWcmd;
        ltv_idx_[n_ltv_++] = kQcmd;
      }
      for (int j = 0; j < kNumControls; ++j) {
        if (plant_.has_actuator(j)) ltv_idx_[n_ltv_++] = kEa + j;
      }
      ltv_ = std::make_unique<LtvAnalyzer>(n_ltv_, o.simulation.dt_s, o.simulation.steps(),
                                           o.ltv_options);
      for (LtvMatrix& m : stage_J_) m = LtvMatrix::Zero(n_ltv_, n_ltv_);
      step_M_ = jump_J_ = LtvMatrix::Identity(n_ltv_, n_ltv_);
    }
    if (margins_) {
      sum_.min_pm_deg = sum_.min_delay_margin_s = sum_.min_disk_alpha = kInf;
      sum_.min_disk_gm_db = sum_.min_disk_pm_deg = kInf;
      sum_.max_gm_low_db = -kInf;
    }
  }

  // Starts from x0 with controls u0: the commands start at the state's w and q.
  void Start(const FullState& x0, const ControlVector& u0) {
    y_.head<kNumStates + 1>() = x0;
    y_[kDe] = u0[kElevator];
    y_[kDt] = u0[kThrottle];
    y_[kWcmd] = x0[kW];
    y_[kQcmd] = x0[kQ];
    y_[kEa] = y_[kDe];  // the actuators start at the command
    y_[kEa + 1] = y_[kDt];
    sum_.max_true_cl_abscissa = -std::numeric_limits<double>::infinity();
    sum_.min_true_certificate_margin = std::numeric_limits<double>::infinity();
    sum_.lambda_min = std::numeric_limits<double>::infinity();
    sum_.lambda_max = -std::numeric_limits<double>::infinity();
    sum_.max_cl_abscissa = -std::numeric_limits<double>::infinity();
    sum_.min_certificate_margin = std::numeric_limits<double>::infinity();
    sum_.max_climb_rate_mps = -std::numeric_limits<double>::infinity();
  }

  // The closed-loop field at (tau, yy); the controller's rates into *rates_out when asked.
  Y Derivative(double tau, const Y& yy, ServoRates* rates_out) const {
    const ControlVector cmd = Clamp(yy, lim_);
    const ControlVector u = Applied(yy, cmd);
    const StateVector x = yy.head<kNumStates>();
    const StateVector f = plant_.Derivative(tau, x, u);
    const ControlVector act = ActuatorRates(yy, cmd);
    ServoRates r = ctl_.Rate(Signals(yy, f, act, o_, plant_));
    AntiWindup(yy, lim_, &r.control_rate);
    if (rates_out != nullptr) *rates_out = r;
    Y dy;
    dy.head<kNumStates>() = f;
    dy[kGroundDistance] = GroundSpeed(x);
    if (o_.update == ControlUpdate::kContinuous) {
      dy[kDe] = r.control_rate[0];
      dy[kDt] = r.control_rate[1];
    } else {
      dy[kDe] = 0.0;
      dy[kDt] = 0.0;
    }
    dy[kWcmd] = r.w_cmd_rate;
    dy[kQcmd] = r.q_cmd_rate;
    dy.segment<kNumControls>(kEa) = act;
    return dy;
  }

  // A new step: its gust and sensor errors (step 0's were drawn with the plant).
  void BeginStep(int k) {
    if (k > 0) plant_.NextStep();
  }

  void RecordSample(double t) {
    if (!o_.record_time_series) return;
    const FullState xs = y_.head<kNumStates + 1>();
    ClosedLoopSample s;
    const ControlVector cmd = Clamp(y_, lim_);
    s.base = MakeSample(t, xs, Applied(y_, cmd), plant_.icing().Fraction(t));
    s.delta_e_cmd = cmd[kElevator];
    s.delta_t_cmd = cmd[kThrottle];
    s.u_gust = plant_.gust().u_mps;
    s.w_gust = plant_.gust().w_mps;
    s.ice_believed = design_.Fraction(t);
    s.mu_e = rates_.control_rate[0];
    s.mu_t = rates_.control_rate[1];
    s.lambda = ctl_.design(0).lambda;
    s.sat_e = lim_.AtLimit(0, y_[kDe]);
    s.sat_t = lim_.AtLimit(1, y_[kDt]);
    s.w_cmd = y_[kWcmd];
    s.q_cmd = y_[kQcmd];
    result_.samples.push_back(s);
  }

  // Linearizes at the current state, controls and ice, redesigns every loop and records the
  // designs. False when a CARE failed.
  bool Redesign(double t) {
    // The design model at the state, the time and the commanded controls (the actuator
    // positions when it models the actuators). Sensor errors enter the servo law, not the
    // redesign point (issue 13: "A_i, B_i are the Jacobians of the design model at (x, u, t)";
    // docs/plant.md).
    const ControlVector cmd = Clamp(y_, lim_);
    const StateVector x = y_.head<kNumStates>();
    const ControlVector applied = Applied(y_, cmd);
    Linearization lin;
    Linearize(design_.aircraft(), design_.At(t), x, design_.spec().actuators ? applied : cmd,
              &lin);
    const bool ok = ctl_.Redesign(lin.A, lin.B);
    if (ok && o_.replay_gains != nullptr) HoldReplayedGains();
    ++sum_.n_redesigns;
    if (ok && ltv_) {
      ServoMap();
      double trace = 0.0;
      ClosedLoopJacobian(t, y_, &stage_J_[0], &trace);
      ltv_->SetMetric(stage_J_[0]);
    }
    // The plant at the true state and the controls the aircraft sees.
    bool same = plant_is_design_;
    Linearization plant_lin;
    if (ok && !same) {
      plant_.Linearize(t, x, applied, &plant_lin);
      // With actuators the true loop has their states unless the design models them (it has
      // the plant's lags then: Fly()).
      same = (!plant_.has_actuators() || design_.spec().actuators) && plant_lin.A == lin.A &&
             plant_lin.B == lin.B;
    }
    CoupledEigenvalues coupled_eig;
    double coupled = std::numeric_limits<double>::quiet_NaN();
    if (ok && o_.coupled_spectrum) {
      coupled = CoupledSpectrum(y_, [&](const Y& yy) { return Derivative(t, yy, nullptr); },
                                &coupled_eig);
      sum_.max_coupled_abscissa = std::isnan(sum_.max_coupled_abscissa)
                                      ? coupled
                                      : std::max(sum_.max_coupled_abscissa, coupled);
    }
    const LoopMargins* margins = nullptr;
    if (ok && margins_) margins = &Margins(same ? lin : plant_lin);
    for (int l = 0; l < ctl_.loops(); ++l) {
      const LoopDesign& d = ctl_.design(l);
      TrueLoop& truth = true_[l];
      if (same || !ok) {
        ctl_.BelievedAsTrue(l, &truth);
      } else {
        ctl_.CloseAroundPlant(l, plant_lin.A, plant_lin.B, tau_, &truth);
      }
      if (o_.record_frozen) {
        result_.frozen.push_back(FrozenRecord{t, l, d, truth, coupled, coupled_eig,
                                              margins ? *margins : LoopMargins{}});
      }
      // Ill-conditioned designs are used (their closed loop is certified from K): count them.
      if (d.care_status != CareStatus::kOk && d.care_status != CareStatus::kIllConditioned) {
        continue;
      }
      sum_.lambda_min = std::min(sum_.lambda_min, d.lambda);
      sum_.lambda_max = std::max(sum_.lambda_max, d.lambda);
      sum_.max_cl_abscissa = std::max(sum_.max_cl_abscissa, d.closed_abscissa);
      sum_.min_certificate_margin = std::min(sum_.min_certificate_margin, d.certificate_margin);
      sum_.max_riccati_rel_residual = std::max(sum_.max_riccati_rel_residual, d.care_residual);
      sum_.max_true_cl_abscissa = std::max(sum_.max_true_cl_abscissa, truth.abscissa);
      sum_.min_true_certificate_margin =
          std::min(sum_.min_true_certificate_margin, truth.certificate_margin);
    }
    ChooseSubsteps();
    return ok;
  }

  // One simulation step from t: RK4 sub-steps (continuous update) or the held rate applied
  // after the step (discrete update), then the controls clamped to their limits.
  void Advance(double t) {
    const double dt = o_.simulation.dt_s;
    ServoRates r0;
    auto f = [&](double tau, const Y& yy) { return Derivative(tau, yy, nullptr); };
    if (o_.update == ControlUpdate::kDiscrete) Derivative(t, y_, &r0);
    const double h = dt / substeps_;
    if (ltv_) {
      AdvanceVariational(t, h, f);
    } else {
      for (int j = 0; j < substeps_; ++j) Rk4Step(f, t + j * h, h, &y_);
    }
    if (o_.update == ControlUpdate::kDiscrete) {
      y_[kDe] += dt * r0.control_rate[0];
      y_[kDt] += dt * r0.control_rate[1];
    }
    y_[kDe] = lim_.Clamp(0, y_[kDe]);
    y_[kDt] = lim_.Clamp(1, y_[kDt]);
    y_[kEa] = lim_.Clamp(0, y_[kEa]);
    y_[kEa + 1] = lim_.Clamp(1, y_[kEa + 1]);
  }

  // The end of a step: the rates there, the sample, the running LQR cost.
  detail::StepEnd After(double t_next) {
    const Y dy = Derivative(t_next, y_, &rates_);
    RecordSample(t_next);
    sum_.cost_lqr +=
        o_.simulation.dt_s *
        ctl_.LqrRunningCost(
            Signals(y_, dy.head<kNumStates>(), dy.segment<kNumControls>(kEa), o_, plant_),
            rates_);
    return detail::StepEnd{y_.head<kNumStates>(), Applied(y_, Clamp(y_, lim_)), dy[kH]};
  }

  // The rates at the start (for the first sample).
  void StartRates() { Derivative(0.0, y_, &rates_); }
  FullState state() const { return y_.head<kNumStates + 1>(); }
  bool finite() const { return y_.allFinite(); }

 // The time-varying analysis after the last step (docs/ltv.md).
  void FinishLtv() {
    if (!ltv_) return;
    sum_.ltv = ltv_->Finish();
    result_.ltv_windows = ltv_->windows();
    result_.ltv_transition = ltv_->phi();
    result_.ltv_log_scale = ltv_->log_scale();
  }

 private:
  // The K̄ of the replayed flight's records of this redesign (ClosedLoopOptions::replay_gains).
  void HoldReplayedGains() {
    const std::vector<FrozenRecord>& r = *o_.replay_gains;
    const std::size_t first = static_cast<std::size_t>(sum_.n_redesigns) * ctl_.loops();
    if (first + ctl_.loops() > r.size()) return;  // the replayed flight ended: keep the designs
    for (int l = 0; l < ctl_.loops(); ++l) ctl_.HoldGain(l, r[first + l].design.K);
  }

  // The servo law's exact linear map (it is affine in its signals): columns for x (5), ẋ (5),
  // the actuator rates (2), w_cmd and q_cmd; rows μ_e, μ_t, ẇ_cmd, q̇_cmd.
  void ServoMap() {
    auto column = [&](const ServoSignals& s, int c) {
      const ServoRates r = ctl_.Rate(s);
      servo_(0, c) = r.control_rate[0];
      servo_(1, c) = r.control_rate[1];
      servo_(2, c) = r.w_cmd_rate;
      servo_(3, c) = r.q_cmd_rate;
    };
    ServoSignals zero;
    zero.x.setZero();
    zero.xdot.setZero();
    for (int i = 0; i < kNumStates; ++i) {
      ServoSignals s = zero;
      s.x[i] = 1.0;
      column(s, i);
      s = zero;
      s.xdot[i] = 1.0;
      column(s, kNumStates + i);
    }
    for (int j = 0; j < kNumControls; ++j) {
      ServoSignals s = zero;
      s.actuator_rate[j] = 1.0;
      column(s, 2 * kNumStates + j);
    }
    ServoSignals s = zero;
    s.w_cmd = 1.0;
    column(s, 2 * kNumStates + 2);
    s = zero;
    s.q_cmd = 1.0;
    column(s, 2 * kNumStates + 3);
  }

  // The Jacobian of the closed-loop field at (tau, yy) with the gains in force, on the
  // variational states (exact: the plant's AD Jacobians and the servo's linear map); a control
  // at or beyond a limit is frozen (zero row, and the aircraft does not see its variation).
  // `held_rates`: the rows of δe, δt as the rate of the servo law even with the discrete update
  // (whose field holds them still; its jump after the step has these rows).
  void ClosedLoopJacobian(double tau, const Y& yy, LtvMatrix* J, double* trace,
                          bool held_rates = false) const {
    using Row = Eigen::Matrix<double, 1, kNy>;
    const ControlVector cmd = Clamp(yy, lim_);
    const ControlVector u = Applied(yy, cmd);
    Linearization lin;
    plant_.Linearize(tau, yy.head<kNumStates>(), u, &lin);
    Eigen::Matrix<double, kNumControls, kNy> dcmd = Eigen::Matrix<double, kNumControls, kNy>::Zero();
    Eigen::Matrix<double, kNumControls, kNy> du = Eigen::Matrix<double, kNumControls, kNy>::Zero();
    bool free[kNumControls];
    for (int j = 0; j < kNumControls; ++j) {
      const double v = yy[kDe + j];
      free[j] = v > lim_.lo[j] && v < lim_.hi[j];
      if (free[j]) dcmd(j, kDe + j) = 1.0;
      if (plant_.has_actuator(j)) {
        du(j, kEa + j) = 1.0;
      } else {
        du.row(j) = dcmd.row(j);
      }
    }
    Eigen::Matrix<double, kNumStates, kNy> F;
    F.setZero();
    F.leftCols<kNumStates>() = lin.A;
    F.noalias() += lin.B * du;
    Eigen::Matrix<double, kNumControls, kNy> act = Eigen::Matrix<double, kNumControls, kNy>::Zero();
    for (int j = 0; j < kNumControls; ++j) {
      if (!plant_.has_actuator(j)) continue;
      const ActuatorChannel& c = plant_.actuator(j);
      const double raw = (cmd[j] - yy[kEa + j]) / c.tau_s;
      if (std::abs(raw) < c.rate_limit) {
        act.row(j) = dcmd.row(j) / c.tau_s;
        act(j, kEa + j) -= 1.0 / c.tau_s;
      }
    }
    Eigen::Matrix<double, 4, kNy> R;
    R.setZero();
    R.leftCols<kNumStates>() = servo_.leftCols<kNumStates>();
    R.noalias() += servo_.middleCols<kNumStates>(kNumStates) * F;
    R.noalias() += servo_.middleCols<kNumControls>(2 * kNumStates) * act;
    R.col(kWcmd) += servo_.col(2 * kNumStates + 2);
    R.col(kQcmd) += servo_.col(2 * kNumStates + 3);
    auto row = [&](int i) -> Row {
      if (i < kNumStates) return F.row(i);
      if (i == kDe || i == kDt) {
        const int j = i - kDe;
        if ((o_.update == ControlUpdate::kDiscrete && !held_rates) || !free[j]) return Row::Zero();
        return R.row(j);
      }
      if (i == kWcmd) return R.row(2);
      if (i == kQcmd) return R.row(3);
      return act.row(i - kEa);
    };
    double tr = 0.0;
    for (int a = 0; a < n_ltv_; ++a) {
      const Row r = row(ltv_idx_[a]);
      for (int b = 0; b < n_ltv_; ++b) (*J)(a, b) = r[ltv_idx_[b]];
      tr += (*J)(a, a);
    }
    *trace = tr;
  }

  // The substeps of a step with the variational equation: the derivative of each RK4 sub-step
  // map, M = I + h/6·(K1 + 2K2 + 2K3 + K4) with K1 = J1, K2 = J2(I + h/2·K1),
  // K3 = J3(I + h/2·K2), K4 = J4(I + h·K3) at the stages' own points (the same bits of y).
  template <typename Field>
  void AdvanceVariational(double t, double h, Field& f) {
    step_M_.setIdentity();
    double trace_integral = 0.0;
    double tr[4];
    if (o_.update == ControlUpdate::kDiscrete) {
      // The held rate μ(t_k, y_k) is applied after the sub-steps (δu += dt·μ): its derivative
      // at y_k enters M below.
      ClosedLoopJacobian(t, y_, &jump_J_, &tr[0], true);
    }
    for (int j = 0; j < substeps_; ++j) {
      Rk4Step(f, t + j * h, h, &y_, [&](int i, double tau, const Y& yy) {
        ClosedLoopJacobian(tau, yy, &stage_J_[i], &tr[i]);
      });
      trace_integral += h / 6.0 * (tr[0] + 2.0 * tr[1] + 2.0 * tr[2] + tr[3]);
      if (n_ltv_ == 7) {
        SubstepMap<7>(h);  // the default structure: fixed-size products
      } else {
        SubstepMap<Eigen::Dynamic>(h);
      }
    }
    if (o_.update == ControlUpdate::kDiscrete) {
      // Rows 5, 6 of the variational state are δe, δt.
      step_M_.middleRows(5, 2) += o_.simulation.dt_s * jump_J_.middleRows(5, 2);
    }
    ltv_->Step(step_M_, trace_integral);
  }

  // One sub-step's map from the stage Jacobians, M = I + h/6·(K1 + 2K2 + 2K3 + K4), multiplied
  // into step_M_ (N: the state count when fixed, for fixed-size products).
  template <int N>
  void SubstepMap(double h) {
    using M = Eigen::Matrix<double, N, N, 0, N == Eigen::Dynamic ? kMaxLtvStates : N,
                            N == Eigen::Dynamic ? kMaxLtvStates : N>;
    const int n = n_ltv_;
    auto J = [&](int i) { return Eigen::Map<const M>(stage_J_[i].data(), n, n); };
    M K = J(0);
    M sum = K;
    for (int i = 1; i < 4; ++i) {
      const double c = i == 3 ? h : 0.5 * h;
      M next = J(i);
      next.noalias() += c * (J(i) * K);
      K = next;
      sum += (i == 3 ? 1.0 : 2.0) * K;
    }
    sum *= h / 6.0;
    sum.diagonal().array() += 1.0;
    Eigen::Map<M> step(step_M_.data(), n, n);
    const M prev = step;
    step.noalias() = sum * prev;
  }

  // The margins of the loop as flown at this frozen time (the plant's Jacobians `plant`), and
  // the run's worst margins.
  const LoopMargins& Margins(const Linearization& plant) {
    LoopTransfer loop;
    const std::span<const LoopDesign> designs(&ctl_.design(0), ctl_.loops());
    const MarginStatus built = icestab::ArsLqrLoop(ctl_.options().structure, designs, plant.A,
                                                   plant.B, XdotSignal::kMeasured, &loop, tau_);
    if (built != MarginStatus::kOk) {
      unbuilt_ = LoopMargins{};
      unbuilt_.status = built;
      unbuilt_.message = "the loop does not fit the margin analysis (docs/margins.md)";
      ++sum_.margin_failures;
      return unbuilt_;
    }
    const LoopMargins& m = margins_->Compute(loop);
    if (m.status != MarginStatus::kOk) {
      ++sum_.margin_failures;
      return m;
    }
    sum_.min_pm_deg = std::min({sum_.min_pm_deg, m.e.pm_deg, m.t.pm_deg});
    sum_.min_delay_margin_s =
        std::min({sum_.min_delay_margin_s, m.e.delay_margin_s, m.t.delay_margin_s});
    sum_.min_disk_alpha = std::min(sum_.min_disk_alpha, m.disk_alpha);
    sum_.min_disk_gm_db = std::min(sum_.min_disk_gm_db, m.disk_gm_db);
    sum_.min_disk_pm_deg = std::min(sum_.min_disk_pm_deg, m.disk_pm_deg);
    sum_.max_gm_low_db = std::max({sum_.max_gm_low_db, m.e.gm_low_db, m.t.gm_low_db});
    return m;
  }

  // The actuators' rates at (y, cmd) (0 without actuators).
  ControlVector ActuatorRates(const Y& y, const ControlVector& cmd) const {
    ControlVector r;
    for (int j = 0; j < kNumControls; ++j) r[j] = plant_.ActuatorRate(j, cmd[j], y[kEa + j]);
    return r;
  }

  // The controls the aircraft sees: the actuator positions where there are actuators, else
  // the (clamped) commands.
  ControlVector Applied(const Y& y, const ControlVector& cmd) const {
    if (!plant_.has_actuators()) return cmd;
    ControlVector u = cmd;
    for (int j = 0; j < kNumControls; ++j) {
      if (plant_.has_actuator(j)) u[j] = y[kEa + j];
    }
    return u;
  }

  // The fewest equal RK4 sub-steps that keep |λ|·h within the bound for every closed-loop
  // eigenvalue of the current design, believed and true (the true loop is what is integrated).
  void ChooseSubsteps() {
    substeps_ = 1;
    if (o_.rk4_max_eig_step <= 0.0) return;
    double max_abs = 0.0;
    for (int l = 0; l < ctl_.loops(); ++l) {
      const LoopDesign& d = ctl_.design(l);
      for (int i = 0; i < d.eig_closed.size(); ++i) max_abs = std::max(max_abs, std::abs(d.eig_closed[i]));
      const TrueLoop& truth = true_[l];
      for (int i = 0; i < truth.eigenvalues.size(); ++i) {
        max_abs = std::max(max_abs, std::abs(truth.eigenvalues[i]));
      }
    }
    const double needed = std::ceil(max_abs * o_.simulation.dt_s / o_.rk4_max_eig_step);
    substeps_ = static_cast<int>(std::clamp(needed, 1.0, static_cast<double>(o_.max_substeps)));
    sum_.max_substeps_used = std::max(sum_.max_substeps_used, substeps_);
  }

  detail::PlantRuntime plant_;
  const DesignModel& design_;
  ArsLqrController& ctl_;
  const ClosedLoopOptions& o_;
  const detail::ControlLimits lim_;
  ClosedLoopResult& result_;
  ClosedLoopSummary& sum_;
  Y y_;
  ServoRates rates_;  // the controller's rates at the last sample
  int substeps_ = 1;
  std::unique_ptr<MarginAnalyzer> margins_;  // with ClosedLoopOptions::margins
  const bool plant_is_design_;
  std::array<double, kNumControls> tau_{};  // actuator lags (0: none)
  std::array<TrueLoop, kMaxLoops> true_;    // the current design's true loops
  LoopMargins unbuilt_;                      // the record of a loop the analysis cannot take
  // The time-varying analysis (ClosedLoopOptions::ltv): its states (indices into Y), the
  // servo's linear map, the stage Jacobians and step transition.
  std::unique_ptr<LtvAnalyzer> ltv_;
  std::array<int, kMaxLtvStates> ltv_idx_{};
  int n_ltv_ = 0;
  Eigen::Matrix<double, 4, 2 * kNumStates + 4> servo_ =
      Eigen::Matrix<double, 4, 2 * kNumStates + 4>::Zero();
  std::array<LtvMatrix, 4> stage_J_;
  LtvMatrix jump_J_, step_M_;
  static constexpr double kInf = std::numeric_limits<double>::infinity();
};

}  // namespace

PlantInstance MakePlant(const Aircraft& ac, const IcingModel& icing, const StateVector& trim,
                        const PlantSpec& spec) {
  PlantInstance plant;
  plant.aircraft = &ac;
  plant.icing = &icing;
  plant.spec = spec;
  plant.trim_altitude_m = trim[kH];
  plant.trim_airspeed_mps = Airspeed(trim);
  return plant;
}

ClosedLoopResult SimulateArsLqr(const Aircraft& ac, const IcingModel& icing, const FullState& x0,
                                const ControlVector& u0, ArsLqrController* controller,
                                const ClosedLoopOptions& o) {
  const PlantInstance plant = MakePlant(ac, icing, x0.head<kNumStates>());
  const DesignModel design(ac, icing.schedule(), DesignModelSpec{});
  return SimulateArsLqr(plant, design, x0, u0, controller, o);
}

ClosedLoopResult SimulateArsLqr(const PlantInstance& plant, const DesignModel& design,
                                const FullState& x0, const ControlVector& u0,
                                ArsLqrController* controller, const ClosedLoopOptions& o) {
  ClosedLoopResult result;
  ClosedLoopSummary& sum = result.summary;
  const std::string problem = detail::ValidatePlantRun(o, plant);
  if (!problem.empty()) {
    sum.status = FlightStatus::kBadInput;
    sum.message = problem;
    return result;
  }
  const int n_steps = o.simulation.steps();
  if (o.record_time_series) {
    result.samples.reserve(ReservedRecords(static_cast<std::size_t>(n_steps) + 1));
  }
  if (o.record_frozen) {
    result.frozen.reserve(ReservedRecords(static_cast<std::size_t>(n_steps / o.steps + 1) *
                                          static_cast<std::size_t>(controller->loops())));
  }
  ArsLqrRun run(plant, design, controller, o, &result);
  run.Start(x0, u0);
  if (!run.Redesign(0.0)) {
    sum.status = FlightStatus::kRiccatiFailed;
    sum.message = detail::StopMessage(0.0, controller->failure());
    sum.t_end_s = 0.0;
    return result;
  }
  run.StartRates();
  run.RecordSample(0.0);
  detail::LoopSkeleton loop(*plant.aircraft, o, x0.head<kNumStates>(), u0, &sum);
  if (o.optimal_bound) loop.RecordChargedControls(&result.charged_controls);
  auto before = [&](int k, double t) {
    run.BeginStep(k);
    if (k > 0 && k % o.steps == 0 && !run.Redesign(t)) {
      loop.Stop(FlightStatus::kRiccatiFailed, t, controller->failure());
      return false;
    }
    return true;
  };
  auto on_envelope_stop = [&](double t_next) {
    if (run.finite()) run.RecordSample(t_next);
  };
  loop.Finish(loop.Run(before, [&](double t) { run.Advance(t); }, [&] { return run.state(); },
                       on_envelope_stop, [&](double t_next) { return run.After(t_next); }));
  run.FinishLtv();
  if (sum.n_redesigns == 0 || !std::isfinite(sum.lambda_min)) {
    sum.lambda_min = sum.lambda_max = 0.0;
  }
  return result;
}

}  // namespace icestab
