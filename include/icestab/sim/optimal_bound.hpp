// SPDX-License-Identifier: GPL-3.0-or-later
#pragma once
/// @file The optimal-cost bound of a flight (`analysis.optimal_bound`, docs/controller.md,
/// "Optimal-cost bound"): the full-horizon nonlinear optimal control of the plant, known
/// exactly (aircraft, ice, gusts), minimizing the cost J that runs report,
///
///     J(u) = Σ_{k<K} dt·[(x_{k+1} − x_ref)'Q(x_{k+1} − x_ref) + (u_k − u_ref)'R(u_k − u_ref)]
///     s.t.   x_{k+1} = F_k(x_k, u_k)   (the simulation's RK4 step, u_k held over the step),
///            u_min ≤ u_k ≤ u_max       (the aircraft's limits, where every plant clamps),
///
/// by sequential quadratic programming on the sparse QP core (control/qp.hpp): Gauss–Newton
/// Hessian (J's own, exact: J is quadratic in x and u), exact Jacobians of F_k (forward-mode
/// AD through the RK4 stages), and an Armijo line search on J along the nonlinear rollout, so
/// that every iterate is a feasible trajectory and J never rises above the start's.

#include <string>
#include <string_view>
#include <vector>

#include "icestab/control/qp.hpp"
#include "icestab/model/aircraft.hpp"
#include "icestab/model/dynamics.hpp"
#include "icestab/model/icing.hpp"

namespace icestab {

struct PlantInstance;

/// A matrix in the variables [x (5), u (2)] of one step.
using StageMatrix = Eigen::Matrix<double, kNumStates + kNumControls, kNumStates + kNumControls>;

/// A discrete-time model with held controls: x_{k+1} = F_k(x_k, u_k) and its Jacobians.
class StepModel {
 public:
  virtual ~StepModel() = default;
  /// x_{k+1} of step k from x, u.
  virtual StateVector Step(int k, const StateVector& x, const ControlVector& u) const = 0;
  /// x_{k+1} and the exact Jacobians A = ∂F_k/∂x, B = ∂F_k/∂u at (x, u).
  virtual StateVector StepWithJacobians(int k, const StateVector& x, const ControlVector& u,
                                        StateMatrix* A, InputMatrix* B) const = 0;
  /// The curvature Σ_i y_i ∇²F_{k,i}(x, u) of step k weighted by y (the dynamics rows'
  /// multipliers), in the variables [x, u]: 7×7, symmetric. `relative_step` (> 0, < 1): the
  /// relative step of a model that computes it by differences (SqpOptions::curvature_step);
  /// others ignore it. Returns false when the model does not provide it (the SQP then stays
  /// Gauss–Newton); the default.
  virtual bool WeightedCurvature(int k, const StateVector& x, const ControlVector& u,
                                 const StateVector& y, double relative_step,
                                 StageMatrix* curvature) const;
};

/// The plant's RK4 step of dt with the controls held (the simulation's `Rk4Step`, ice at each
/// stage's time, the gust of step k held over it as the plant runtime draws it), `substeps`
/// equal RK4 sub-steps per step. The aircraft and the icing model must outlive it.
class AircraftStepModel : public StepModel {
 public:
  /// @param gusts one per step (empty: calm air). @param substeps ≥ 1.
  AircraftStepModel(const Aircraft& aircraft, const IcingModel& icing, double dt_s, int substeps,
                    std::vector<Gust> gusts = {});
  StateVector Step(int k, const StateVector& x, const ControlVector& u) const override;
  StateVector StepWithJacobians(int k, const StateVector& x, const ControlVector& u,
                                StateMatrix* A, InputMatrix* B) const override;
  /// By central differences of the exact (AD) Jacobians, the step of each variable v
  /// relative_step·max(1, |v|).
  bool WeightedCurvature(int k, const StateVector& x, const ControlVector& u, const StateVector& y,
                         double relative_step, StageMatrix* curvature) const override;

 private:
  const Gust& GustOf(int k) const;
  const Aircraft& ac_;
  const IcingModel& icing_;
  double dt_;
  int substeps_;
  std::vector<Gust> gusts_;
};

/// The gust held over each of the first `steps` steps of the plant (the plant runtime's draws
/// for its noise seed; all zero without turbulence).
std::vector<Gust> PlantGusts(const PlantInstance& plant, double dt_s, int steps);

/// The tracking cost of J: diagonal weights on the state after each step and on the control
/// held over it.
struct TrackingCost {
  double dt_s = 0.1;
  StateVector q = StateVector::Zero();    ///< weights of (x_{k+1} − x_ref)², per state
  StateVector x_ref = StateVector::Zero();
  ControlVector r = ControlVector::Zero();  ///< weights of (u_k − u_ref)², per control
  ControlVector u_ref = ControlVector::Zero();
};

/// J's own weights (sim/closed_loop.hpp, ClosedLoopSummary::cost_J): 1 on h − h_ref, u − u_ref,
/// δe − δe₀, δt − δt₀.
TrackingCost RunCost(double dt_s, double h_ref_m, double u_ref_mps, const ControlVector& u_trim);

struct OptimalControlProblem {
  StateVector x0 = StateVector::Zero();
  int steps = 0;  ///< K ≥ 1
  TrackingCost cost;
  ControlVector u_min = ControlVector::Zero();
  ControlVector u_max = ControlVector::Zero();
};

/// The cost J of the trajectory x (x[0] = x0, K + 1 states) under controls u (K).
double TrajectoryCost(const TrackingCost& cost, const std::vector<StateVector>& x,
                      const std::vector<ControlVector>& u);

struct SqpOptions {
  int max_iterations = 100;  ///< QPs solved at most (≥ 1)
  /// Solved when the KKT residual (SqpResult::kkt_residual, relative, dimensionless) is ≤ this
  /// (> 0, finite). Convergence is linear (ratio ~0.5 per QP with exact_curvature, up to 0.997
  /// without, on the paper's 100 s flights); near 1e-6 the predicted decrease reaches J's
  /// rounding (docs/controller.md, "Optimal-cost bound").
  double tolerance = 1e-6;
  /// Sufficient-decrease fraction of the line search, in (0, 1): a step of length α is taken
  /// if J falls by at least armijo·α·|∇J'δz|.
  double armijo = 1e-4;
  double backtrack = 0.5;   ///< the line search's step shrink factor, in (0, 1)
  int max_backtracks = 40;  ///< step shrinks per line search, at most (≥ 0)
  /// Full steps taken, per solve, where the predicted decrease is below J's rounding (64ε·J)
  /// and the line search cannot judge a step (SqpResult::rounding_steps), at most (≥ 0). Each
  /// is taken if J rises by no more than its rounding and not above the start's J. 0: none,
  /// the solve then ends `line_search_failed` where the predicted decrease reaches J's rounding.
  int max_rounding_steps = 10;
  /// From the second QP on, add the dynamics' curvature weighted by the last QP's multipliers
  /// (StepModel::WeightedCurvature; each stage's block made positive semidefinite) to the
  /// Gauss–Newton Hessian: Newton-like convergence where Gauss–Newton's is slow. false: pure
  /// Gauss–Newton.
  bool exact_curvature = true;
  /// The relative central-difference step of the curvature (StepModel::WeightedCurvature's
  /// relative_step; dimensionless, each variable v steps by this·max(1, |v|)), in (0, 1).
  /// The default ≈ ε^{1/3} balances truncation and rounding, both ~1e-10 relative.
  double curvature_step = 6e-6;
  QpOptions qp;  ///< the QP of every step (control/qp.hpp)

  /// "" when valid, else the first problem: the field, what is allowed and the value given
  /// (the QP's options' problems prefixed "qp.", as QpOptions::Validate words them).
  std::string Validate() const;
};

enum class SqpStatus {
  kNotRun,
  kSolved,            ///< KKT residual ≤ tolerance
  kMaxIterations,     ///< max_iterations QPs solved first
  kLineSearchFailed,  ///< no step decreased J (at a rounding-level stationary point, typically)
  kQpFailed,          ///< a step's QP did not end `solved`
  kBadInput,          ///< sizes, bounds, a non-finite start, invalid options
};
/// "not_run", "solved", "max_iterations", "line_search_failed", "qp_failed", "bad_input".
std::string_view ToString(SqpStatus s);

/// The outcome. x, u is always a feasible trajectory (the rollout of u from x0) and
/// cost ≤ start_cost, whatever the status (except kBadInput: empty).
struct SqpResult {
  SqpStatus status = SqpStatus::kNotRun;
  std::string message;
  std::vector<ControlVector> u;  ///< K
  std::vector<StateVector> x;    ///< K + 1, x[0] = x0
  double cost = 0.0;             ///< J(u)
  double start_cost = 0.0;       ///< J of the start (the rollout of the clamped start controls)
  /// At the returned point, with the multipliers of the last QP (solved there):
  /// max(‖∇J + A'y + C'λ‖∞, max_i |λ_i|·slack_i) / max(1, ‖∇J‖∞) — stationarity of the
  /// Lagrangian and complementarity relative to the gradient's scale; the dynamics hold
  /// exactly (rollout) and the bounds by construction. NaN if no QP was solved there.
  double kkt_residual = 0.0;
  int iterations = 0;     ///< QPs solved
  int qp_iterations = 0;  ///< interior-point iterations, summed
  int exact_curvature_iterations = 0;  ///< QPs whose Hessian had the dynamics' curvature
  /// Full steps taken where the predicted decrease was below J's rounding (at most
  /// SqpOptions::max_rounding_steps; J may rise by its rounding, 64ε·J, at each, never above
  /// start_cost).
  int rounding_steps = 0;
};

/// Solves the problem from `u_start` (K controls, clamped into the bounds first). Never throws:
/// a bad problem, start or options (options.Validate()) is kBadInput with the message.
SqpResult SolveOptimalControl(const StepModel& model, const OptimalControlProblem& problem,
                              const std::vector<ControlVector>& u_start,
                              const SqpOptions& options = {});

struct ClosedLoopOptions;

/// The bound of one run (what Fly() computes with ClosedLoopOptions::optimal_bound): the plant
/// `plant` (its aircraft's limits, its icing, its gusts) from x0 over charged.size() steps of
/// options.simulation.dt_s, J's weights with options' references and the trim controls
/// u_trim, started from `charged` (ClosedLoopResult::charged_controls), `substeps` RK4
/// sub-steps per step. When the held rollout of `charged` is not finite (a run that diverged),
/// the SQP starts from u_trim held instead, and its message says so.
SqpResult SolveRunBound(const PlantInstance& plant, const StateVector& x0,
                        const ControlVector& u_trim, const ClosedLoopOptions& options,
                        int substeps, const std::vector<ControlVector>& charged,
                        const SqpOptions& sqp = {});

}  // namespace icestab
