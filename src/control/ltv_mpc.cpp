// SPDX-License-Identifier: GPL-3.0-or-later
// LTV-MPC on the ARS-LQR design model: include/icestab/control/ltv_mpc.hpp,
// docs/controller.md ("LTV-MPC").
#include "icestab/control/ltv_mpc.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace icestab {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// The options' range limits over the aircraft's (NaN: the aircraft's).
double Or(double v, double fallback) { return std::isnan(v) ? fallback : v; }

}  // namespace

std::string LtvMpcOptions::Validate() const {
  if (horizon_steps < 1) return "horizon_steps must be >= 1";
  if (!(std::isfinite(sample_s) && sample_s >= 0.0)) return "sample_s must be >= 0 (0: dt)";
  if (!(std::isfinite(elevator_rate_limit_rad_s) && elevator_rate_limit_rad_s > 0.0) ||
      !(std::isfinite(throttle_rate_limit_per_s) && throttle_rate_limit_per_s > 0.0)) {
    return "rate limits must be finite and > 0";
  }
  for (double v : {elevator_min_rad, elevator_max_rad, throttle_min, throttle_max}) {
    if (std::isinf(v)) return "range limits must be finite (or unset)";
  }
  if (!std::isnan(elevator_min_rad) && !std::isnan(elevator_max_rad) &&
      !(elevator_min_rad < elevator_max_rad)) {
    return "elevator range: min must be < max";
  }
  if (!std::isnan(throttle_min) && !std::isnan(throttle_max) && !(throttle_min < throttle_max)) {
    return "throttle range: min must be < max";
  }
  if (std::string p = qp.Validate(); !p.empty()) return "qp: " + p;
  if (std::string p = dare.Validate(); !p.empty()) return "dare: " + p;
  return {};
}

LtvMpcController::LtvMpcController(const LtvMpcOptions& options, const ArsLqrOptions& design,
                                   const StateMatrix& clean_A, const InputMatrix& clean_B,
                                   const MpcLimits& limits, double T)
    : options_(options),
      servo_(design, clean_A, clean_B),
      limits_(limits),
      T_(T),
      dare_(options.dare),
      qp_(options.qp) {
  if (std::string p = options.Validate(); !p.empty()) {
    throw std::invalid_argument("LtvMpcController: " + p);
  }
  if (design.structure != ServoStructure::kFull) {
    throw std::invalid_argument("LtvMpcController: the servo structure must be full");
  }
  if (!(std::isfinite(T) && T > 0.0)) {
    throw std::invalid_argument("LtvMpcController: the sample period must be > 0");
  }
  for (int j = 0; j < kNumControls; ++j) {
    if (!(limits.lo[j] < limits.hi[j]) || !(limits.rate[j] > 0.0) || !std::isfinite(limits.lo[j]) ||
        !std::isfinite(limits.hi[j]) || !std::isfinite(limits.rate[j])) {
      throw std::invalid_argument("LtvMpcController: limits must be finite, lo < hi, rate > 0");
    }
  }
  failure_.reserve(512);
  // Sizes: z̄ from the servo model of the clean trim.
  servo_.ServoModel(0, clean_A, clean_B, &servo_design_.Abar, &servo_design_.Bbar,
                    &servo_design_.Q, &servo_design_.R);
  nz_ = static_cast<int>(servo_design_.Abar.rows());
  const int nx = nz_ + kNumControls;
  data_.A = Eigen::MatrixXd::Zero(nx, nx);
  data_.B = Eigen::MatrixXd::Zero(nx, kNumControls);
  data_.Q = Eigen::MatrixXd::Zero(nx, nx);
  data_.P = Eigen::MatrixXd::Zero(nx, nx);
  data_.S = Eigen::MatrixXd::Zero(nx, kNumControls);
  data_.R = Eigen::MatrixXd::Identity(kNumControls, kNumControls);
  data_.horizon = options.horizon_steps;
  data_.u_min.resize(kNumControls);
  data_.u_max.resize(kNumControls);
  data_.du_min = Eigen::VectorXd::Constant(kNumControls, -kInf);
  data_.du_max = Eigen::VectorXd::Constant(kNumControls, kInf);
  data_.x_min = Eigen::VectorXd::Constant(nx, -kInf);
  data_.x_max = Eigen::VectorXd::Constant(nx, kInf);
  for (int j = 0; j < kNumControls; ++j) {
    data_.u_min[j] = -limits.rate[j];
    data_.u_max[j] = limits.rate[j];
    data_.x_min[nz_ + j] = limits.lo[j];
    data_.x_max[nz_ + j] = limits.hi[j];
    // δ_{k+1} = δ_k + T·μ_k
    data_.A(nz_ + j, nz_ + j) = 1.0;
    data_.B(nz_ + j, j) = T;
  }
  x0_ = Eigen::VectorXd::Zero(nx);
  u_prev_ = Eigen::VectorXd::Zero(kNumControls);
}

MpcLimits ResolveMpcLimits(const LtvMpcOptions& o, const ControlLimits& aircraft) {
  MpcLimits l;
  l.lo = {Or(o.elevator_min_rad, aircraft.elevator_min_rad), Or(o.throttle_min, aircraft.throttle_min)};
  l.hi = {Or(o.elevator_max_rad, aircraft.elevator_max_rad), Or(o.throttle_max, aircraft.throttle_max)};
  l.rate = {o.elevator_rate_limit_rad_s, o.throttle_rate_limit_per_s};
  return l;
}

bool LtvMpcController::Redesign(const StateMatrix& A, const InputMatrix& B) {
  failure_.clear();
  servo_.ServoModel(0, A, B, &servo_design_.Abar, &servo_design_.Bbar, &servo_design_.Q,
                    &servo_design_.R);
  const double lambda = servo_.DegreeOfStability(0, A, B);
  DiscreteLqrModel m;
  const DareStateMatrix Ac = servo_design_.Abar, Qc = servo_design_.Q;
  const DareInputMatrix Bc = servo_design_.Bbar;
  const DareWeightMatrix Rc = servo_design_.R;
  if (!DiscretizeLqr(Ac, Bc, Qc, Rc, T_, &m, lambda)) {
    failure_.assign("MPC: the servo model could not be discretized (non-finite)");
    return false;
  }
  const DareResult& d = dare_.Solve(m);
  if (!d.ok()) {
    failure_.assign("MPC: discrete Riccati ");
    failure_ += ToString(d.status);
    failure_ += ": ";
    failure_ += d.message;
    return false;
  }
  model_ = m;
  K_ = d.K;
  lambda_ = lambda;
  const int n = nz_;
  // The scaled prediction model (DiscretizeLqr with Λ): x̃_{k+1} = e^{ΛT}(Ad x̃_k + Bd ũ_k),
  // the commanded controls' rows too.
  const double growth = std::exp(lambda * T_);
  data_.A.topLeftCorner(n, n) = m.A;
  data_.B.topRows(n) = m.B;
  for (int j = 0; j < kNumControls; ++j) {
    data_.A(n + j, n + j) = growth;
    data_.B(n + j, j) = growth * T_;
  }
  data_.Q.topLeftCorner(n, n) = m.Q;
  data_.S.topRows(n) = m.S;
  data_.R = m.R;
  data_.P.topLeftCorner(n, n) = d.P;
  designed_ = true;
  fresh_ = true;
  return true;
}

void LtvMpcController::ScaleRateBounds(QpProblem* problem) const {
  // Bounds on the scaled variables: ũ_k = e^{ΛkT} μ_k (docs/controller.md).
  constexpr int nu = kNumControls;
  for (int k = 0; k < options_.horizon_steps; ++k) {
    const double scale_u = std::exp(lambda_ * T_ * k);
    for (int j = 0; j < nu; ++j) {
      problem->l[k * nu + j] = -limits_.rate[j] * scale_u;
      problem->u[k * nu + j] = limits_.rate[j] * scale_u;
    }
  }
}

void LtvMpcController::ScaleBounds() {
  // The rates, then δ̃_{k+1} = e^{Λ(k+1)T} δ_{k+1} (docs/controller.md).
  ScaleRateBounds(&problem_);
  const int np = options_.horizon_steps;
  constexpr int nu = kNumControls;
  for (int k = 0; k < np; ++k) {
    const double scale_x = std::exp(lambda_ * T_ * (k + 1));
    for (int j = 0; j < nu; ++j) {
      const int row = 2 * np * nu + k * nu + j;  // δ_{k+1}'s rows
      problem_.l[row] = limits_.lo[j] * scale_x;
      problem_.u[row] = limits_.hi[j] * scale_x;
    }
  }
}

double LtvMpcController::LqrRunningCost(const ServoSignals& s, const Eigen::Vector2d& mu) const {
  ServoRates r;
  r.control_rate = mu;
  return servo_.LqrRunningCost(s, r);
}

const MpcMove& LtvMpcController::Move(const LoopVector& zbar, const ControlVector& delta) {
  if (!designed_) throw std::logic_error("LtvMpcController::Move before a successful Redesign");
  x0_.head(nz_) = zbar;
  x0_.tail<kNumControls>() = delta;
  const bool condensed = options_.qp.kkt_form == QpKktForm::kCondensed;
  if (condensed) {
    PrepareCondensed();
  } else if (!built_) {
    problem_ = BuildLinearMpcQp(data_, x0_, u_prev_);
    built_ = true;
    ScaleBounds();
  } else {
    if (fresh_) {
      UpdateLinearMpcMatrices(data_, &problem_);
      ScaleBounds();
    }
    SetLinearMpcInitialState(data_, x0_, u_prev_, &problem_);
  }
  fresh_ = false;
  const QpResult& r = qp_.SolveWarm(condensed ? condensed_.problem : problem_);
  move_.qp_status = r.status;
  move_.qp_iterations = r.iterations;
  if (r.status == QpStatus::kSolved) {
    move_.source = MpcMoveSource::kQp;
    move_.mu = r.z.head<kNumControls>();
  } else {
    // Fallback: the discrete LQR move, clipped to the rate limits and to what keeps δ within
    // its range at the end of the sample (δ linear over the sample: the whole sample then).
    move_.source = MpcMoveSource::kFallbackLqr;
    const Eigen::Vector2d lqr = -(K_ * zbar);
    for (int j = 0; j < kNumControls; ++j) {
      const double lo = std::max(-limits_.rate[j], (limits_.lo[j] - delta[j]) / T_);
      const double hi = std::min(limits_.rate[j], (limits_.hi[j] - delta[j]) / T_);
      // A δ outside its range (lo > hi) moves back at the full rate.
      move_.mu[j] = lo <= hi ? std::clamp(lqr[j], lo, hi) : (delta[j] > limits_.hi[j]
                                                                 ? -limits_.rate[j]
                                                                 : limits_.rate[j]);
    }
  }
  return move_;
}

// The QP condensed to its inputs (QpKktForm::kCondensed; docs/controller.md): built at the
// first move, its matrices rewritten in place after each redesign, its bounds scaled for Λ.
void LtvMpcController::PrepareCondensed() {
  constexpr int nu = kNumControls;
  const int nx = nz_ + nu;
  if (!built_) {
    // The prediction model's structure: z̄'s block dense, δ_{k+1} = e^{ΛT}(δ_k + T·μ_k).
    MpcPattern pattern;
    pattern.a = MpcPattern::Mask::Constant(nx, nx, false);
    pattern.a.topLeftCorner(nz_, nz_).setConstant(true);
    pattern.b = MpcPattern::Mask::Constant(nx, nu, false);
    pattern.b.topRows(nz_).setConstant(true);
    for (int j = 0; j < nu; ++j) pattern.a(nz_ + j, nz_ + j) = pattern.b(nz_ + j, j) = true;
    condensed_ = BuildCondensedMpcQp(data_, x0_, u_prev_, &pattern);
    built_ = true;
  } else if (fresh_) {
    UpdateCondensedMpcMatrices(data_, &condensed_);
  }
  if (fresh_) {
    // Bounds of the scaled variables: the rates, then δ̃_k = e^{ΛkT} δ_k.
    ScaleRateBounds(&condensed_.problem);
    for (std::size_t r = 0; r < condensed_.state_row_index.size(); ++r) {
      const int index = condensed_.state_row_index[r];
      const int k = index / nx + 1, j = index % nx - nz_;  // the row of δ_{k}, control j
      const double scale_x = std::exp(lambda_ * T_ * k);
      condensed_.state_lower[static_cast<Eigen::Index>(r)] = limits_.lo[j] * scale_x;
      condensed_.state_upper[static_cast<Eigen::Index>(r)] = limits_.hi[j] * scale_x;
    }
  }
  SetCondensedMpcInitialState(data_, x0_, u_prev_, &condensed_);
}

}  // namespace icestab
