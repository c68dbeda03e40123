// SPDX-License-Identifier: GPL-3.0-or-later
#pragma once
/// @file LTV-MPC: input-constrained model predictive control on the ARS-LQR design model
/// (issue 16 item 2; the paper's conclusion: "include input constraints in the MPC
/// framework"). docs/controller.md, "LTV-MPC".
///
/// At each redesign the design model's linearization (A_i, B_i) is servo-augmented exactly as
/// ARS-LQR's full structure does it (ArsLqrController::ServoModel: z̄ = [h̃, ũ, ẋ], μ = u̇ and
/// the Table 8 weights) and discretized exactly at the MPC's sample period T with μ held over
/// the sample (DiscretizeLqr: Ad, Bd and the continuous cost integrated over the sample, Qd,
/// Sd, Rd). The commanded controls δ = [δe, δt] are appended to the prediction state
/// (δ_{k+1} = δ_k + T·μ_k, weight zero), so that the horizon's QP
///
///     min Σ_{k<Np} (z̄_k'Qd z̄_k + 2 z̄_k'Sd μ_k + μ_k'Rd μ_k) + z̄_Np'P z̄_Np
///     s.t. z̄_{k+1} = Ad z̄_k + Bd μ_k,  δ_{k+1} = δ_k + T μ_k,
///          |μ_k| ≤ rate limits,  δ_min ≤ δ_{k+1} ≤ δ_max      (k = 0…Np−1)
///
/// bounds both the rates (every instant: μ is constant over a sample) and the ranges (every
/// instant: δ is linear over a sample). P is the DARE's solution (DareSolver), so with no
/// active constraint the first move is the infinite-horizon discrete LQR's, μ_0 = −K_d z̄_0.
/// The QP (QpSolver; by default condensed to the moves, QpKktForm::kCondensed) keeps one
/// sparsity pattern for the whole run and is warm-started from the previous solve. A QP that
/// does not end `solved` is counted and replaced by the fallback move: −K_d z̄_0 clipped to the
/// rate limits and to what keeps δ in range after the sample.

#include <array>
#include <limits>
#include <string>

#include <Eigen/Core>

#include "icestab/control/ars_lqr.hpp"
#include "icestab/control/discrete_lqr.hpp"
#include "icestab/control/qp.hpp"
#include "icestab/model/aircraft.hpp"
#include "icestab/model/dynamics.hpp"

namespace icestab {

/// The LTV-MPC's default QP options: the condensed QP (kkt_form = kCondensed) and steps
/// that go 0.9999 of the way to the boundary instead of the core's 0.99 (step_fraction):
/// warm-started from the previous sample's plan the interior-point method then needs ~3
/// iterations per QP instead of ~5.7 (docs/performance.md, "The QP condensed to its moves").
inline QpOptions LtvMpcQpOptions() {
  QpOptions o;
  o.kkt_form = QpKktForm::kCondensed;
  o.step_fraction = 0.9999;
  return o;
}

struct LtvMpcOptions {
  /// Np: moves over the horizon (default 30: 3 s at the 0.1 s simulation step).
  int horizon_steps = 30;
  /// The sample period T (s) at which the QP is solved and μ held; 0: the simulation step.
  /// A run needs it to be a whole number of simulation steps.
  double sample_s = 0.0;
  /// Rate limits |δė| (rad/s) and |δṫ| (1/s). Defaults: docs/controller.md, "LTV-MPC" (the
  /// paper gives none).
  double elevator_rate_limit_rad_s = 30.0 * 3.14159265358979323846 / 180.0;
  double throttle_rate_limit_per_s = 0.5;
  /// Range limits of the commanded controls; NaN: the aircraft's (Table 3: ±25°, 0…1).
  double elevator_min_rad = std::numeric_limits<double>::quiet_NaN();
  double elevator_max_rad = std::numeric_limits<double>::quiet_NaN();
  double throttle_min = std::numeric_limits<double>::quiet_NaN();
  double throttle_max = std::numeric_limits<double>::quiet_NaN();
  /// The QP's options (LtvMpcQpOptions); its kkt_form chooses the QP itself: kCondensed (the
  /// default) solves it over the moves alone (BuildCondensedMpcQp), kAugmented and
  /// kNormalEquations over moves and predicted states (BuildLinearMpcQp) — the same plan to
  /// the QP's tolerance, the condensed one 3× faster (docs/controller.md, "How the QP is
  /// solved").
  QpOptions qp = LtvMpcQpOptions();
  DareOptions dare;
  /// "" when valid (limits consistent, horizon ≥ 1, sample ≥ 0), else the first problem.
  std::string Validate() const;
};

/// The limits the MPC plans within, [δe, δt] (resolved: no NaN).
struct MpcLimits {
  std::array<double, kNumControls> lo{};
  std::array<double, kNumControls> hi{};
  std::array<double, kNumControls> rate{};  ///< |δ̇| ≤ rate
};

/// The limits of `options` over the aircraft's range limits (unset options: the aircraft's).
MpcLimits ResolveMpcLimits(const LtvMpcOptions& options, const ControlLimits& aircraft);

/// How the last move was made.
enum class MpcMoveSource {
  kQp,                ///< the QP's first move (the QP ended `solved`)
  kFallbackLqr,       ///< the QP failed: −K_d z̄ clipped to the limits
};

struct MpcMove {
  Eigen::Vector2d mu = Eigen::Vector2d::Zero();  ///< [δė, δṫ], held over the sample
  MpcMoveSource source = MpcMoveSource::kQp;
  QpStatus qp_status = QpStatus::kNotRun;
  int qp_iterations = 0;
};

/// The MPC workspace of one run (one per thread). Redesign and Move allocate nothing after
/// the first Move (the QP's first solve allocates its workspace).
class LtvMpcController {
 public:
  /// @param design ARS-LQR's options whose structure (must be kFull), weights and modeled
  ///   actuators define the servo model; clean_A, clean_B as for ArsLqrController.
  /// @param limits resolved limits; T the sample period (s, > 0).
  /// @throws std::invalid_argument on invalid options, a sequential structure or limits.
  LtvMpcController(const LtvMpcOptions& options, const ArsLqrOptions& design,
                   const StateMatrix& clean_A, const InputMatrix& clean_B,
                   const MpcLimits& limits, double T);

  /// The MPC model at the design model's linearization (A, B): servo model, Van Loan, DARE,
  /// the QP's matrices. False (the previous model kept; failure() says why) when the
  /// discretization or the DARE fails; the first Redesign must succeed before Move.
  bool Redesign(const StateMatrix& A, const InputMatrix& B);

  /// The move for the measured augmented state z̄ (AugmentedState) and the controls δ
  /// commanded now (the start of the sample). No allocation after the first call.
  const MpcMove& Move(const LoopVector& zbar, const ControlVector& delta);

  /// z̄ of the servo at these signals (ArsLqrController::AugmentedState of the full loop).
  LoopVector AugmentedState(const ServoSignals& s) const { return servo_.AugmentedState(0, s); }
  /// The continuous running LQR cost z̄'Qz̄ + μ'Rμ (ARS-LQR's cost_lqr integrand).
  double LqrRunningCost(const ServoSignals& s, const Eigen::Vector2d& mu) const;

  const DiscreteLqrModel& model() const { return model_; }  ///< Ad, Bd, Qd, Sd, Rd
  const DareResult& dare() const { return dare_.result(); }
  const DareGainMatrix& gain() const { return K_; }          ///< K_d of the current design
  const QpResult& qp_result() const { return qp_.result(); }
  /// The QP of the last move (over μ alone in the condensed form, docs/controller.md).
  const QpProblem& qp_problem() const {
    return options_.qp.kkt_form == QpKktForm::kCondensed ? condensed_.problem : problem_;
  }
  const MpcLimits& limits() const { return limits_; }
  const LtvMpcOptions& options() const { return options_; }
  const LoopDesign& servo_model() const { return servo_design_; }  ///< Ā, B̄, Q, R only
  int n_servo() const { return nz_; }  ///< states of z̄ (7, 9 with modeled actuators)
  double period() const { return T_; }
  /// Λ of the current design (ARS-LQR's Eq. 53 reading at the same linearization; the QP is
  /// the e^{2Λt}-weighted problem in scaled variables, docs/controller.md).
  double lambda() const { return lambda_; }
  const std::string& failure() const { return failure_; }

 private:
  void ScaleBounds();  // the problem's bounds for the scaled variables of the current Λ
  // The rate rows' bounds (C's first Np·nu rows in both QPs) scaled for the current Λ.
  void ScaleRateBounds(QpProblem* problem) const;
  void PrepareCondensed();  // the condensed QP for this move (kkt_form kCondensed)

  LtvMpcOptions options_;
  ArsLqrController servo_;  // the servo augmentation, Λ and z̄ (never designs)
  double lambda_ = 0.0;
  MpcLimits limits_;
  double T_;
  int nz_ = 0;
  LoopDesign servo_design_;  // Ā, B̄, Q, R of the last redesign
  DiscreteLqrModel model_;
  DareSolver dare_;
  DareGainMatrix K_;
  LinearMpcData data_;  // the prediction model [z̄; δ] (sized once)
  QpProblem problem_;          // the QP over [μ, z̄, δ] (augmented, normal-equations forms)
  CondensedMpcQp condensed_;  // the QP over μ alone (the condensed form)
  QpSolver qp_;
  bool built_ = false;   // problem_ built (first Move)
  bool fresh_ = false;   // data_ changed since problem_'s matrices were written
  bool designed_ = false;
  Eigen::VectorXd x0_, u_prev_;  // QP initial state [z̄; δ] and the (unused) rate reference
  MpcMove move_;
  std::string failure_;
};

}  // namespace icestab
