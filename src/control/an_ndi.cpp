// SPDX-License-Identifier: GPL-3.0-or-later
#include "icestab/control/an_ndi.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <sstream>

namespace icestab {
namespace {

// ---------------------------------------------------------------- the law, once

// Scalar helpers that run in double (the same bits as the plain calls) and under forward AD.
inline double Hypot(double a, double b) { return std::hypot(a, b); }
template <typename Der>
Eigen::AutoDiffScalar<Der> Hypot(const Eigen::AutoDiffScalar<Der>& a,
                                 const Eigen::AutoDiffScalar<Der>& b) {
  using std::sqrt;
  return sqrt(a * a + b * b);
}
template <typename T>
T Clamp(const T& v, double lo, double hi) {  // std::clamp's choice; a bound has no derivative
  if (v < lo) return T(lo);
  if (hi < v) return T(hi);
  return v;
}
inline double Value(double v) { return v; }
template <typename Der>
double Value(const Eigen::AutoDiffScalar<Der>& v) {
  return v.value();
}

template <typename T>
using Channels = Eigen::Matrix<T, kNdiChannels, 1>;

// What Eq. 31 and its cascade compute at one sample (Sample's record, Law's value).
template <typename T>
struct LawValues {
  T climb_cmd, theta_cmd, q_cmd;
  Channels<T> x_d, xdot_d;
  Eigen::Matrix<T, kNumControls, 1> cmd;  ///< unclamped; valid when g_condition is
  double det = 0.0;
  double g_condition = 0.0;
};

// The cascade and Eq. 31 at measured x, observer x_a and estimate d̂ (docs/controller.md).
template <typename T>
void EvaluateLaw(const Aircraft& ac, const AnNdiOptions& o, double theta_trim,
                 const Eigen::Matrix<T, kNumStates, 1>& x, const Channels<T>& x_a,
                 const Channels<T>& d_hat, double h_ref, double u_ref, LawValues<T>* out) {
  using std::asin;
  // The cascade: altitude → pitch → pitch rate, and velocity.
  const T alpha = detail::Atan2(x[kW], x[kU]);
  const T v = Hypot(x[kU], x[kW]);
  const T e_h = h_ref - x[kH];
  if (o.altitude_law == AltitudeLaw::kClimbRate) {
    out->climb_cmd = Clamp<T>(o.k_h * e_h, -o.max_climb_rate_mps, o.max_climb_rate_mps);
    out->theta_cmd = alpha + asin(Clamp<T>(out->climb_cmd / v, -1.0, 1.0));
  } else {
    out->climb_cmd = T(0.0);
    out->theta_cmd = theta_trim + Clamp<T>(o.k_h * e_h, -o.max_pitch_command_rad,
                                           o.max_pitch_command_rad);
  }
  out->q_cmd = o.k_theta * (out->theta_cmd - x[kTheta]);
  out->x_d << T(u_ref), x[kW], out->q_cmd;
  out->xdot_d << o.k_u * (u_ref - x[kU]), T(0.0), o.k_q * (out->q_cmd - x[kQ]);

  // The affine split (Eq. 18, NominalAffine) and Eq. 31 on the inverted channels u̇ (row 0)
  // and q̇ (row 2).
  using Controls = Eigen::Matrix<T, kNumControls, 1>;
  const auto f0 = LongitudinalDerivative<T>(ac, ac.aero, x, Controls(T(0.0), T(0.0)));
  const auto fe = LongitudinalDerivative<T>(ac, ac.aero, x, Controls(T(1.0), T(0.0)));
  const auto ft = LongitudinalDerivative<T>(ac, ac.aero, x, Controls(T(0.0), T(1.0)));
  Channels<T> rhs;
  for (int i = 0; i < kNdiChannels; ++i) {
    const int s = kChannelState[i];
    const T& xi = x[s];
    rhs[i] = out->xdot_d[i] - o.k_a[i] * (xi - x_a[i]) - d_hat[i] - f0[s] -
             o.k_b[i] * (x_a[i] - out->x_d[i]);
  }
  const T g00 = fe[kU] - f0[kU], g01 = ft[kU] - f0[kU];
  const T g10 = fe[kQ] - f0[kQ], g11 = ft[kQ] - f0[kQ];
  const T det = g00 * g11 - g01 * g10;
  out->det = Value(det);
  const double scale = std::hypot(Value(g00), Value(g01)) * std::hypot(Value(g10), Value(g11));
  out->g_condition = scale > 0.0 ? std::abs(out->det) / scale : 0.0;
  const T& r0 = rhs[kChannelU];
  const T& r1 = rhs[kChannelQ];
  out->cmd << (g11 * r0 - g01 * r1) / det, (g00 * r1 - g10 * r0) / det;
}

}  // namespace

std::string_view ChannelName(int channel) {
  switch (channel) {
    case kChannelU: return "u";
    case kChannelW: return "w";
    case kChannelQ: return "q";
  }
  return "?";
}

std::string_view ToString(AltitudeLaw a) {
  return a == AltitudeLaw::kClimbRate ? "climb_rate" : "pitch";
}

// ---------------------------------------------------------------- RBF pieces

void RunningZScore::Update(const RbfInput& x) {
  ++n_;
  const RbfInput delta = x - mean_;
  mean_ += delta / static_cast<double>(n_);
  m2_ += delta.cwiseProduct(x - mean_);
}

RbfInput RunningZScore::StdDev() const {
  if (n_ < 2) return RbfInput::Zero();
  return (m2_ / static_cast<double>(n_ - 1)).cwiseMax(0.0).cwiseSqrt();
}

RbfInput RunningZScore::Z(const RbfInput& x) const {
  const RbfInput sd = StdDev().cwiseMax(floors_);
  return (x - mean_).cwiseQuotient(sd);
}

int OnlineKMeans::Update(const RbfInput& z) {
  int best = 0;
  double best_d2 = (z - centres_.col(0)).squaredNorm();
  for (int j = 1; j < kRbfUnits; ++j) {
    const double d2 = (z - centres_.col(j)).squaredNorm();
    if (d2 < best_d2) {
      best_d2 = d2;
      best = j;
    }
  }
  ++counts_[best];
  centres_.col(best) += (z - centres_.col(best)) / static_cast<double>(counts_[best]);
  return best;
}

RbfFeatures GaussianFeatures(const RbfInput& z, const RbfCentres& centres,
                             const std::array<double, kRbfUnits>& widths) {
  RbfFeatures phi;
  for (int j = 0; j < kRbfUnits; ++j) {
    phi[j] = std::exp(-0.5 * (z - centres.col(j)).squaredNorm() / widths[j]);
  }
  return phi;
}

RbfCentres DefaultInitialCentres() {
  RbfCentres c;
  const double s[kRbfUnits] = {-1.5, -0.5, 0.5, 1.5};
  const double inv = 1.0 / std::sqrt(static_cast<double>(kRbfInputs));
  for (int j = 0; j < kRbfUnits; ++j) c.col(j).setConstant(s[j] * inv);
  return c;
}

// ---------------------------------------------------------------- options

std::string AnNdiOptions::Validate() const {
  auto positive = [](double v) { return std::isfinite(v) && v > 0.0; };
  if (!positive(k_u) || !positive(k_h) || !positive(k_theta) || !positive(k_q)) {
    return "cascade gains k_u, k_h, k_theta, k_q must be > 0";
  }
  if (!positive(max_climb_rate_mps)) return "max_climb_rate must be > 0 m/s";
  if (!positive(max_pitch_command_rad)) return "max_pitch_command must be > 0 rad";
  for (int i = 0; i < kNdiChannels; ++i) {
    if (!positive(k_a[i])) return "observer gains k_a must be > 0";
    if (!(std::isfinite(k_b[i]) && k_b[i] >= 0.0)) return "k_b must be >= 0";
    if (!positive(p[i])) return "P entries must be > 0";
  }
  if (!positive(gamma)) return "gamma must be > 0";
  if (!(std::isfinite(sigma) && sigma >= 0.0)) return "sigma must be >= 0";
  for (double w : widths) {
    if (!positive(w)) return "RBF widths must be > 0";
  }
  for (double f : zscore_floor) {
    if (!positive(f)) return "z-score floors must be > 0";
  }
  if (!positive(singular_tolerance)) return "singular_tolerance must be > 0";
  return {};
}

AnNdiOptions PaperClimbAnNdi() { return AnNdiOptions{}; }

AnNdiOptions PaperCruiseAnNdi() {
  AnNdiOptions o;
  o.k_q = 0.55;
  o.k_a = {1.23, 1.23, 0.5};
  return o;
}

// ---------------------------------------------------------------- controller

AffineChannels NominalAffine(const Aircraft& ac, const StateVector& x) {
  // The model is affine in u (Eq. 18): f = F(x, 0) and g's columns F(x, e_j) − F(x, 0) are
  // exact up to rounding; the unit steps keep that rounding at the level of F itself.
  const StateVector f0 = LongitudinalDerivative<double>(ac, ac.aero, x, ControlVector::Zero());
  const StateVector fe =
      LongitudinalDerivative<double>(ac, ac.aero, x, ControlVector(1.0, 0.0));
  const StateVector ft =
      LongitudinalDerivative<double>(ac, ac.aero, x, ControlVector(0.0, 1.0));
  AffineChannels a;
  for (int i = 0; i < kNdiChannels; ++i) {
    const int s = kChannelState[i];
    a.f[i] = f0[s];
    a.g(i, kElevator) = fe[s] - f0[s];
    a.g(i, kThrottle) = ft[s] - f0[s];
  }
  return a;
}

AnNdiController::AnNdiController(const Aircraft& ac, const AnNdiOptions& options,
                                 const StateVector& x0)
    : ac_(&ac),
      options_(options),
      theta_trim_(x0[kTheta]),
      zscore_(RbfInput(options.zscore_floor.data())),
      kmeans_(DefaultInitialCentres()) {
  if (std::string problem = options.Validate(); !problem.empty()) {
    throw std::invalid_argument("AnNdiController: " + problem);
  }
  for (int i = 0; i < kNdiChannels; ++i) state_.x_a[i] = x0[kChannelState[i]];
}

ChannelVector AnNdiController::DisturbanceEstimate(const AdaptiveState& s) const {
  if (!options_.adapt) return ChannelVector::Zero();
  return s.w.transpose() * last_.phi;
}

bool AnNdiController::Sample(const StateVector& x, const ControlVector& u_prev, double h_ref,
                             double u_ref, ControlVector* u) {
  const AnNdiOptions& o = options_;
  // RBF input, statistics, centres, features (Table 2, steps 3.5–3.6.2).
  RbfInput X;
  X << x[kU], x[kW], x[kQ], x[kTheta], u_prev[kElevator], u_prev[kThrottle];
  zscore_.Update(X);
  const RbfInput z = zscore_.Z(X);
  kmeans_.Update(z);
  last_.phi = GaussianFeatures(z, kmeans_.centres(), o.widths);

  last_.d_hat = DisturbanceEstimate(state_);
  LawValues<double> law;
  EvaluateLaw<double>(*ac_, o, theta_trim_, x, state_.x_a, last_.d_hat, h_ref, u_ref, &law);
  last_.climb_cmd = law.climb_cmd;
  last_.theta_cmd = law.theta_cmd;
  last_.q_cmd = law.q_cmd;
  last_.x_d = law.x_d;
  last_.xdot_d = law.xdot_d;
  last_.g_condition = law.g_condition;
  if (!(last_.g_condition >= o.singular_tolerance) || !std::isfinite(law.det)) {
    std::ostringstream why;
    why << "control matrix g(x) of Eq. 31 singular: |det g| / (|g_u| |g_q|) = "
        << last_.g_condition << " < " << o.singular_tolerance;
    failure_ = why.str();
    return false;
  }
  ControlVector cmd = law.cmd;
  if (!cmd.allFinite()) {
    failure_ = "Eq. 31 gave a non-finite control";
    return false;
  }
  cmd[kElevator] = std::clamp(cmd[kElevator], ac_->limits.elevator_min_rad,
                              ac_->limits.elevator_max_rad);
  cmd[kThrottle] =
      std::clamp(cmd[kThrottle], ac_->limits.throttle_min, ac_->limits.throttle_max);
  *u = cmd;
  return true;
}

bool AnNdiController::Law(const StateVector& x, const ChannelVector& x_a,
                          const ControlVector& u_prev, double h_ref, double u_ref,
                          ControlVector* u) const {
  const AnNdiOptions& o = options_;
  ChannelVector d_hat = ChannelVector::Zero();
  if (o.adapt) {
    RbfInput X;
    X << x[kU], x[kW], x[kQ], x[kTheta], u_prev[kElevator], u_prev[kThrottle];
    d_hat = state_.w.transpose() * GaussianFeatures(zscore_.Z(X), kmeans_.centres(), o.widths);
  }
  LawValues<double> law;
  EvaluateLaw<double>(*ac_, o, theta_trim_, x, x_a, d_hat, h_ref, u_ref, &law);
  if (!(law.g_condition >= o.singular_tolerance) || !std::isfinite(law.det) ||
      !law.cmd.allFinite()) {
    return false;
  }
  (*u)[kElevator] =
      std::clamp(law.cmd[kElevator], ac_->limits.elevator_min_rad, ac_->limits.elevator_max_rad);
  (*u)[kThrottle] =
      std::clamp(law.cmd[kThrottle], ac_->limits.throttle_min, ac_->limits.throttle_max);
  return true;
}

bool AnNdiController::LawJacobian(const StateVector& x, const ChannelVector& x_a,
                                  const ControlVector& u_prev, double h_ref, double u_ref,
                                  AnNdiLawJacobian* out) const {
  // Directions: x (5), x_a (3), u_prev (2), d̂ at fixed Φ (3).
  constexpr int kN = kNumStates + kNdiChannels + kNumControls + kNdiChannels;
  constexpr int kDhat = kNumStates + kNdiChannels + kNumControls;
  using Derivatives = Eigen::Matrix<double, kN, 1>;
  using Dual = Eigen::AutoDiffScalar<Derivatives>;
  const AnNdiOptions& o = options_;
  Eigen::Matrix<Dual, kNumStates, 1> xd;
  Channels<Dual> ad;
  Eigen::Matrix<Dual, kNumControls, 1> ud;
  for (int i = 0; i < kNumStates; ++i) xd[i] = Dual(x[i], kN, i);
  for (int i = 0; i < kNdiChannels; ++i) ad[i] = Dual(x_a[i], kN, kNumStates + i);
  for (int j = 0; j < kNumControls; ++j) ud[j] = Dual(u_prev[j], kN, kNumStates + kNdiChannels + j);
  // d̂ = Ŵᵀ Φ(z(X)) with the statistics and centres held: z_k = (X_k − mean_k)/sd_k.
  Channels<Dual> d_hat;
  for (int i = 0; i < kNdiChannels; ++i) d_hat[i] = Dual(0.0, kN, kDhat + i);
  if (o.adapt) {
    using std::exp;
    const Eigen::Matrix<Dual, kRbfInputs, 1> X(
        (Eigen::Matrix<Dual, kRbfInputs, 1>() << xd[kU], xd[kW], xd[kQ], xd[kTheta],
         ud[kElevator], ud[kThrottle]).finished());
    const RbfInput sd = zscore_.StdDev().cwiseMax(RbfInput(o.zscore_floor.data()));
    Eigen::Matrix<Dual, kRbfInputs, 1> z;
    for (int k = 0; k < kRbfInputs; ++k) z[k] = (X[k] - zscore_.mean()[k]) / sd[k];
    for (int j = 0; j < kRbfUnits; ++j) {
      Dual d2(0.0);
      for (int k = 0; k < kRbfInputs; ++k) {
        const Dual e = z[k] - kmeans_.centres()(k, j);
        d2 += e * e;
      }
      const Dual phi = exp(-0.5 * d2 / o.widths[j]);
      for (int i = 0; i < kNdiChannels; ++i) d_hat[i] += state_.w(j, i) * phi;
    }
  }
  LawValues<Dual> law;
  EvaluateLaw<Dual>(*ac_, o, theta_trim_, xd, ad, d_hat, h_ref, u_ref, &law);
  if (!(law.g_condition >= o.singular_tolerance) || !std::isfinite(law.det)) return false;
  const double lo[kNumControls] = {ac_->limits.elevator_min_rad, ac_->limits.throttle_min};
  const double hi[kNumControls] = {ac_->limits.elevator_max_rad, ac_->limits.throttle_max};
  AnNdiLawJacobian j;
  for (int c = 0; c < kNumControls; ++c) {
    const double v = law.cmd[c].value();
    if (!std::isfinite(v) || !law.cmd[c].derivatives().allFinite()) return false;
    j.u[c] = std::clamp(v, lo[c], hi[c]);
    j.saturated[c] = v < lo[c] || hi[c] < v;
    if (j.saturated[c]) continue;  // the rows stay zero
    const Derivatives& d = law.cmd[c].derivatives();
    j.K_x.row(c) = d.head<kNumStates>().transpose();
    j.K_a.row(c) = d.segment<kNdiChannels>(kNumStates).transpose();
    j.K_u.row(c) = d.segment<kNumControls>(kNumStates + kNdiChannels).transpose();
    j.K_d.row(c) = d.segment<kNdiChannels>(kDhat).transpose();
  }
  j.phi = last_.phi;
  *out = j;
  return true;
}

AdaptiveState AnNdiController::Rates(const StateVector& x, const ControlVector& u,
                                     const AdaptiveState& s) const {
  const AnNdiOptions& o = options_;
  const StateVector f = LongitudinalDerivative<double>(*ac_, ac_->aero, x, u);
  const ChannelVector d_hat = DisturbanceEstimate(s);
  AdaptiveState ds;
  for (int i = 0; i < kNdiChannels; ++i) {
    const double xi = x[kChannelState[i]];
    const double e_a = xi - s.x_a[i];
    ds.x_a[i] = f[kChannelState[i]] + d_hat[i] + o.k_a[i] * e_a;
    if (o.adapt) {
      ds.w.col(i) = (o.gamma * o.p[i] * e_a) * last_.phi - (o.gamma * o.sigma) * s.w.col(i);
    } else {
      ds.w.col(i).setZero();
    }
  }
  return ds;
}

}  // namespace icestab

namespace icestab {

MarginStatus AnNdiSampledLoop(const Linearization& plant, const Linearization& nominal,
                              const AnNdiLawJacobian& law, const AnNdiOptions& options,
                              const std::array<double, kNumControls>& actuator_tau, double T,
                              LoopTransfer* out, AnNdiAdaptation adaptation) {
  if (!(std::isfinite(T) && T > 0.0)) return MarginStatus::kBadInput;
  if (!(plant.A.allFinite() && plant.B.allFinite() && nominal.A.allFinite() &&
        nominal.B.allFinite() && law.K_x.allFinite() && law.K_a.allFinite() &&
        law.K_d.allFinite() && law.K_u.allFinite() && law.phi.allFinite())) {
    return MarginStatus::kBadInput;
  }
  // The inverted channels (the ẇ channel's observer and estimate feed nothing u reads).
  constexpr std::array<int, 2> kInverted = {kChannelU, kChannelQ};
  // The continuous part c = [x (5); a (lagged channels); x_a (2); d̂ (2, kLinearized)],
  // inputs [v (2); u_c (2)].
  std::array<int, kNumControls> lag{-1, -1};  // index of each channel's lag state in c
  int n = kNumStates;
  for (int j = 0; j < kNumControls; ++j) {
    const double tau = actuator_tau[j];
    if (!std::isfinite(tau) || tau < 0.0) return MarginStatus::kBadInput;
    if (tau > 0.0) lag[j] = n++;
  }
  const int ia = n;  // first observer state
  n += 2;
  const bool estimates = options.adapt && adaptation == AnNdiAdaptation::kLinearized;
  const int id = n;  // first estimate state
  if (estimates) n += 2;
  const int n_prev = options.adapt ? kNumControls : 0;
  const int N = n + n_prev;
  HoldStateMatrix Ac = HoldStateMatrix::Zero(n, n);
  HoldInputMatrix Bc = HoldInputMatrix::Zero(n, 2 * kNumControls);
  Ac.topLeftCorner<kNumStates, kNumStates>() = plant.A;
  for (int j = 0; j < kNumControls; ++j) {
    if (lag[j] >= 0) {
      Ac.block<kNumStates, 1>(0, lag[j]) = plant.B.col(j);
      Ac(lag[j], lag[j]) = -1.0 / actuator_tau[j];
      Bc(lag[j], j) = 1.0 / actuator_tau[j];
    } else {
      Bc.block<kNumStates, 1>(0, j) = plant.B.col(j);
    }
  }
  const double phi2 = law.phi.squaredNorm();
  for (int r = 0; r < 2; ++r) {
    const int i = kInverted[r];
    const int s = kChannelState[i];
    Ac.block<1, kNumStates>(ia + r, 0) = nominal.A.row(s);
    Ac(ia + r, s) += options.k_a[i];
    Ac(ia + r, ia + r) = -options.k_a[i];
    Bc.block<1, kNumControls>(ia + r, kNumControls) = nominal.B.row(s);
    if (!estimates) continue;
    Ac(ia + r, id + r) = 1.0;  // + d̂_i in Eq. 23
    const double gain = options.gamma * options.p[i] * phi2;
    Ac(id + r, s) = gain;  // Eq. 29 projected on Φ: γP‖Φ‖²(x_i − x_a,i) − γσd̂_i
    Ac(id + r, ia + r) = -gain;
    Ac(id + r, id + r) = -options.gamma * options.sigma;
  }
  HoldStateMatrix Phi;
  HoldInputMatrix Gamma;
  if (!ZeroOrderHold(Ac, Bc, T, &Phi, &Gamma)) return MarginStatus::kBadInput;
  // K over ξ = [c; u_prev].
  MarginOutputMatrix K = MarginOutputMatrix::Zero(kNumControls, N);
  K.leftCols<kNumStates>() = law.K_x;
  for (int r = 0; r < 2; ++r) {
    K.col(ia + r) = law.K_a.col(kInverted[r]);
    if (estimates) K.col(id + r) = law.K_d.col(kInverted[r]);
  }
  if (n_prev > 0) K.rightCols<kNumControls>() = law.K_u;
  out->A.setZero(N, N);
  out->A.topLeftCorner(n, n) = Phi;
  out->B.setZero(N, kNumControls);
  out->B.topRows(n) = Gamma.leftCols<kNumControls>();
  MarginInputMatrix G = MarginInputMatrix::Zero(N, kNumControls);  // [Γ_u; I]
  G.topRows(n) = Gamma.rightCols<kNumControls>();
  if (n_prev > 0) G.bottomRows<kNumControls>().setIdentity();
  out->A.noalias() += G * K;
  out->C = -K;
  out->D.setZero();
  return MarginStatus::kOk;
}

}  // namespace icestab
