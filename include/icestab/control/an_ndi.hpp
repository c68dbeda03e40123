// SPDX-License-Identifier: GPL-3.0-or-later
#pragma once
/// @file AN-NDI: the paper's adaptive neural nonlinear dynamic inversion baseline (§3.1,
/// Table 2, Eqs. 18 and 22–31, Tables 7 and 10). The reading of every equation and gain is in
/// docs/controller.md, "AN-NDI".
///
/// Channels i ∈ {u̇, ẇ, q̇} (the longitudinal ones of Table 10's six). The nominal model is
/// the clean aircraft in affine form ẋ_i = f_i(x) + g_i(x)·u (Eq. 18); icing is the
/// uncertainty d_i (Eq. 22). Per channel:
///   observer      ẋ_a = f(x) + g(x)u + d̂ + k_a(x − x_a)                 (Eq. 23)
///   RBF estimate  d̂_i = Ŵ_iᵀΦ(X),  Φ_j = exp(−½‖z(X) − c_j‖²/ς_j)        (Eqs. 25, 27)
///   weights       Ŵ̇_i = γ·P_i·e_a,i·Φ − γ·σ·Ŵ_i,  e_a = x − x_a           (Eq. 29)
///   control       u = g⁻¹[ẋ_d − k_a(x − x_a) − d̂ − f − k_b(x_a − x_d)]     (Eq. 31)
/// with X = [u, w, q, θ, δe, δt] (Table 2, step 3.5) z-scored by running statistics and the
/// centres c_j from online k-means. The desired (nominal) channel values and rates x_d, ẋ_d
/// come from the NDI cascade altitude → pitch → pitch rate (q̇ channel, elevator) and velocity
/// (u̇ channel, throttle). Only u̇ and q̇ are inverted (two controls); ẇ is observed and
/// estimated but not inverted.
///
/// The controller is sampled once per simulation step (Table 2's loop): Sample() updates the
/// statistics, the centres and Φ, then computes u; between samples the observer and the weights
/// are continuous states integrated with the aircraft (AdaptiveRates). Nothing allocates.

#include <array>
#include <string>
#include <string_view>

#include <Eigen/Core>

#include "icestab/control/margins.hpp"
#include "icestab/model/aircraft.hpp"
#include "icestab/model/dynamics.hpp"

namespace icestab {

inline constexpr int kRbfInputs = 6;    ///< X = [u, w, q, θ, δe, δt]
inline constexpr int kRbfUnits = 4;     ///< Eq. 27: four Gaussians
inline constexpr int kNdiChannels = 3;  ///< u̇, ẇ, q̇
enum NdiChannel : int { kChannelU = 0, kChannelW = 1, kChannelQ = 2 };
/// The state index of each channel (dynamics.hpp order).
inline constexpr std::array<int, kNdiChannels> kChannelState = {kU, kW, kQ};
std::string_view ChannelName(int channel);

using RbfInput = Eigen::Matrix<double, kRbfInputs, 1>;
using RbfFeatures = Eigen::Matrix<double, kRbfUnits, 1>;
using RbfCentres = Eigen::Matrix<double, kRbfInputs, kRbfUnits>;      ///< column j = c_j
using RbfWeights = Eigen::Matrix<double, kRbfUnits, kNdiChannels>;    ///< column i = Ŵ_i
using ChannelVector = Eigen::Matrix<double, kNdiChannels, 1>;

/// Running mean and variance (Welford) of each input, and the z-score
/// z_k = (X_k − mean)/max(std, floor_k). Before two samples the std is 0, so z = (X − mean)/floor.
class RunningZScore {
 public:
  explicit RunningZScore(const RbfInput& floors) : floors_(floors) {}
  void Update(const RbfInput& x);
  RbfInput Z(const RbfInput& x) const;
  const RbfInput& mean() const { return mean_; }
  RbfInput StdDev() const;
  long count() const { return n_; }

 private:
  RbfInput floors_;
  RbfInput mean_ = RbfInput::Zero();
  RbfInput m2_ = RbfInput::Zero();
  long n_ = 0;
};

/// Online (MacQueen) k-means: a new point moves its nearest centre (Euclidean, ties to the lower
/// index) by (z − c)/n, n that centre's count including the point. The initial centres count as
/// one point each.
class OnlineKMeans {
 public:
  explicit OnlineKMeans(const RbfCentres& initial) : centres_(initial) { counts_.fill(1); }
  /// Assigns z, moves that centre; returns its index.
  int Update(const RbfInput& z);
  const RbfCentres& centres() const { return centres_; }
  const std::array<long, kRbfUnits>& counts() const { return counts_; }

 private:
  RbfCentres centres_;
  std::array<long, kRbfUnits> counts_{};
};

/// Eq. 27: Φ_j = exp(−½‖z − c_j‖² / width_j).
RbfFeatures GaussianFeatures(const RbfInput& z, const RbfCentres& centres,
                             const std::array<double, kRbfUnits>& widths);

/// The deterministic initial centres (docs/controller.md): c_j = s_j·(1, …, 1)/√6 with
/// s = (−1.5, −0.5, 0.5, 1.5), i.e. spread along the diagonal of z-space.
RbfCentres DefaultInitialCentres();

/// How the altitude error becomes a pitch command (docs/controller.md, "AN-NDI").
enum class AltitudeLaw {
  /// ḣ_cmd = k_h·(h_ref − h) limited to ±max_climb_rate, θ_cmd = α + asin(ḣ_cmd/V). Default.
  kClimbRate,
  /// θ_cmd = θ_trim + k_h·(h_ref − h) (k_h in rad/m), limited to ±max_pitch_command.
  kPitch,
};
std::string_view ToString(AltitudeLaw a);

struct AnNdiOptions {
  // The cascade (Table 7, first row: k_u is the unnamed first value; docs/controller.md).
  double k_u = 10.0;      ///< u̇_d = k_u·(u_ref − u)  (1/s)
  double k_h = 0.05;      ///< altitude gain (1/s for kClimbRate)
  double k_theta = 0.2;   ///< q_cmd = k_θ·(θ_cmd − θ)  (1/s)
  double k_q = 0.33;      ///< q̇_d = k_q·(q_cmd − q)  (1/s)
  AltitudeLaw altitude_law = AltitudeLaw::kClimbRate;
  double max_climb_rate_mps = 8.0;          ///< |ḣ_cmd| limit (Twin Otter, §4)
  double max_pitch_command_rad = 0.35;      ///< |θ_cmd − θ_trim| limit (kPitch)
  // Per channel [u̇, ẇ, q̇] (Table 7's entries 1, 3 and 5 of the six).
  std::array<double, kNdiChannels> k_a = {1.25, 1.25, 0.5};     ///< observer gains (Eq. 23)
  std::array<double, kNdiChannels> k_b = {0.015, 0.015, 0.06};  ///< desired dynamics (Eq. 30)
  std::array<double, kNdiChannels> p = {0.7, 0.7, 0.075};       ///< P of Eq. 28 (diagonal)
  double gamma = 60.0;   ///< γ of Eq. 29
  double sigma = 1e-6;   ///< σ of Eq. 29
  std::array<double, kRbfUnits> widths = {100.0, 10.0, 1.0, 0.1};  ///< Eq. 27 divisors
  /// z-score floors of [u, w, q, θ, δe, δt] (m/s, m/s, rad/s, rad, rad, 1).
  std::array<double, kRbfInputs> zscore_floor = {1e-2, 1e-2, 1e-4, 1e-4, 1e-4, 1e-4};
  /// false: d̂ ≡ 0 and no weight update (AN-NDI reduces to NDI with the observer).
  bool adapt = true;
  /// g of the inverted channels is singular when |det g| < tol·‖g_u‖·‖g_q‖ (its rows' norms).
  double singular_tolerance = 1e-8;
  std::string Validate() const;
};

/// Table 7, first row of values (read as the climb phase).
AnNdiOptions PaperClimbAnNdi();
/// Table 7, second row of values (read as the cruise phase): k_q 0.55, k_a = (1.23, 1.23, 0.5).
AnNdiOptions PaperCruiseAnNdi();

/// The continuous adaptive states: observer channel states x_a and the weights Ŵ.
struct AdaptiveState {
  ChannelVector x_a = ChannelVector::Zero();
  RbfWeights w = RbfWeights::Zero();
};

/// The affine split of the nominal (clean) model at x: ẋ = f(x) + g(x)·u on the channels.
struct AffineChannels {
  ChannelVector f;
  Eigen::Matrix<double, kNdiChannels, kNumControls> g;
};
/// f and g of the channels by exact differentiation in u (the model is affine in u: Eq. 18).
AffineChannels NominalAffine(const Aircraft& ac, const StateVector& x);

/// What the last sample computed (for records and diagnostics).
struct AnNdiSample {
  ChannelVector x_d = ChannelVector::Zero();     ///< desired channel values (ẇ: w)
  ChannelVector xdot_d = ChannelVector::Zero();  ///< desired channel rates (ẇ: 0)
  ChannelVector d_hat = ChannelVector::Zero();   ///< Ŵᵀ Φ at the sample
  RbfFeatures phi = RbfFeatures::Zero();
  double theta_cmd = 0.0;
  double q_cmd = 0.0;
  double climb_cmd = 0.0;
  double g_condition = 0.0;  ///< |det g| / (‖g_u‖·‖g_q‖)
};

/// The sampled control law u[k] = ĝ(x[k], x_a[k], d̂, u[k−1]) of one sample with the
/// adaptation's slow parts held (docs/controller.md, "AN-NDI margins"): Eq. 31 clamped to the
/// limits, with d̂ = Ŵᵀ Φ(z(X)), X = [u, w, q, θ, u[k−1]], the centres and the z-score
/// statistics (mean, std) as they stand after that sample's updates. Its Jacobians:
struct AnNdiLawJacobian {
  ControlVector u = ControlVector::Zero();  ///< ĝ at the point (clamped)
  Eigen::Matrix<double, kNumControls, kNumStates> K_x =
      Eigen::Matrix<double, kNumControls, kNumStates>::Zero();  ///< ∂u/∂x (measured x)
  Eigen::Matrix<double, kNumControls, kNdiChannels> K_a =
      Eigen::Matrix<double, kNumControls, kNdiChannels>::Zero();  ///< ∂u/∂x_a (observer)
  /// ∂u/∂d̂ at fixed Φ (the estimate's own channel; −g⁻¹ on the inverted channels).
  Eigen::Matrix<double, kNumControls, kNdiChannels> K_d =
      Eigen::Matrix<double, kNumControls, kNdiChannels>::Zero();
  Eigen::Matrix<double, kNumControls, kNumControls> K_u =
      Eigen::Matrix<double, kNumControls, kNumControls>::Zero();  ///< ∂u/∂u[k−1] (through Φ)
  RbfFeatures phi = RbfFeatures::Zero();  ///< the sample's Φ (held over the period)
  /// A channel whose unclamped command is beyond its limit: its rows are zero.
  std::array<bool, kNumControls> saturated{};
};

/// What of the adaptation is a state of the analysed loop (docs/controller.md).
enum class AnNdiAdaptation {
  /// The estimates d̂_i = Ŵ_iᵀΦ at the sample's Φ are loop states (per inverted channel):
  /// linearized, Eq. 29 is ḋ_i = γ·P_i·‖Φ‖²·e_a,i − γσ·d̂_i, exact while Φ is held. Default.
  kLinearized,
  /// The weights Ŵ are frozen (d̂ changes only through Φ(x)): the frozen-weight loop.
  kHeld,
};

class AnNdiController {
 public:
  /// @param x0 the initial state: the observer starts there (e_a(0) = 0) and θ_trim of the
  /// `pitch` altitude law is its θ.
  /// Throws std::invalid_argument when options.Validate() is not empty.
  AnNdiController(const Aircraft& ac, const AnNdiOptions& options, const StateVector& x0);

  /// One sample at the measured state x with the controls in force u_prev: updates the
  /// z-score statistics and the centres with X = [x, u_prev], forms Φ, and computes the new
  /// controls by Eq. 31, clamped to the aircraft's limits. False (and *u unchanged) when g is
  /// singular or a value is not finite; failure() says why.
  bool Sample(const StateVector& x, const ControlVector& u_prev, double h_ref, double u_ref,
              ControlVector* u);

  /// The held law ĝ (AnNdiLawJacobian) at measured x, observer state x_a and previous
  /// controls u_prev: what Sample would command there if its statistics, centres and weights
  /// did not move. Call after Sample. False (and *u unchanged) when g(x) is singular or the
  /// value not finite. No allocation; does not change the controller.
  bool Law(const StateVector& x, const ChannelVector& x_a, const ControlVector& u_prev,
           double h_ref, double u_ref, ControlVector* u) const;
  /// ĝ and its exact Jacobians (forward-mode AD, 13 directions) at the same arguments.
  /// False as Law. No allocation.
  bool LawJacobian(const StateVector& x, const ChannelVector& x_a, const ControlVector& u_prev,
                   double h_ref, double u_ref, AnNdiLawJacobian* out) const;

  /// ṡ of the adaptive states at measured x with controls u and the sample's Φ held.
  AdaptiveState Rates(const StateVector& x, const ControlVector& u, const AdaptiveState& s) const;

  AdaptiveState& state() { return state_; }
  const AdaptiveState& state() const { return state_; }
  const AnNdiSample& last() const { return last_; }
  const OnlineKMeans& kmeans() const { return kmeans_; }
  const RunningZScore& zscore() const { return zscore_; }
  const AnNdiOptions& options() const { return options_; }
  const std::string& failure() const { return failure_; }
  /// d̂ = Ŵᵀ Φ with the current weights and the sample's Φ (zero when not adapting).
  ChannelVector DisturbanceEstimate(const AdaptiveState& s) const;

 private:
  const Aircraft* ac_;
  AnNdiOptions options_;
  double theta_trim_;
  RunningZScore zscore_;
  OnlineKMeans kmeans_;
  AdaptiveState state_;
  AnNdiSample last_;
  std::string failure_;
};

/// AN-NDI's sampled loop at one sample, broken at the plant inputs (docs/controller.md, "AN-NDI
/// margins"): the plant ẋ = A x + B a with actuator lags ȧ_j = (v_j − a_j)/τ_j (a_j = v_j
/// where τ_j = 0); on the inverted channels i ∈ {u̇, q̇} the observer (Eq. 23)
/// ẋ_a,i = f_i(x) + g_i(x)u_c + d̂_i + k_a,i(x_i − x_a,i) linearized on the nominal model and,
/// with kLinearized, the estimates ḋ_i = γP_i‖Φ‖²(x_i − x_a,i) − γσd̂_i — all driven over the
/// period T by the held plant input v and the held command u_c (zero-order hold, exact:
/// ZeroOrderHold); the previous command u_prev[k+1] = u_c[k] (Φ reads it) when adapting; and
/// the held law u_c = K_x x + K_a x_a + K_d d̂ + K_u u_prev. (The ẇ channel's observer and
/// estimate feed nothing the controls read: left out.) L(z) maps v to −u_c:
///   ξ = [x (5); a (lagged channels); x_a (2); d̂ (2, kLinearized); u_prev (2, adapting)],
///   Ad = [[Φ, 0], [0, 0]] + [Γ_u; I]·K,  Bd = [Γ_v; 0],  Cd = −K,  Dd = 0.
/// @param plant the true plant's Jacobians at the sample (true state, applied controls).
/// @param nominal the controller's nominal model's Jacobians at the measured state and the
///   new command (what its observer integrates).
/// @param law the held law's Jacobians at the sample (AnNdiController::LawJacobian).
/// @param actuator_tau the plant's actuator lags on [δe, δt] (s; 0: none).
/// @param T the sample period (s, > 0).
/// @returns kOk, or kBadInput (non-finite entries, T ≤ 0, a negative lag) with `out`
///   untouched. Order ≤ 13. No allocation.
MarginStatus AnNdiSampledLoop(const Linearization& plant, const Linearization& nominal,
                              const AnNdiLawJacobian& law, const AnNdiOptions& options,
                              const std::array<double, kNumControls>& actuator_tau, double T,
                              LoopTransfer* out,
                              AnNdiAdaptation adaptation = AnNdiAdaptation::kLinearized);

}  // namespace icestab
