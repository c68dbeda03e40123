// SPDX-License-Identifier: GPL-3.0-or-later
#pragma once
/// @file Sparse convex quadratic programming for optimal control over a horizon:
///
///     min ½ z'Hz + g'z    subject to    A z = b,    l ≤ C z ≤ u,
///
/// H n×n symmetric ⪰ 0, A p×n (the discretized dynamics), C m×n (bounds on inputs, input rates,
/// states), l and u with entries −∞/+∞ for absent sides. A primal-dual interior-point method
/// (Mehrotra predictor–corrector) whose KKT system (augmented form for general bound rows,
/// simple bounds condensed into the diagonal, quasi-definite after a small regularization)
/// is factored by SuiteSparse, in one of two forms (QpKktForm): the augmented matrix itself,
/// or, when H is block diagonal with small blocks, the Schur complement of its primal block
/// (the normal equations). Either way SuiteSparse AMD orders and SuiteSparse LDL factors: the
/// symbolic analysis once per sparsity pattern, one numeric factorization per iteration,
/// iterative refinement against the unregularized matrix. Method, statuses, accuracy:
/// docs/qp.md.

#include <Eigen/Core>
#include <Eigen/SparseCore>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

namespace icestab {

/// Compressed column storage (Eigen's default, int indices) for H, A and C.
using QpSparseMatrix = Eigen::SparseMatrix<double, Eigen::ColMajor, int>;

/// The problem data. All matrices compressed (makeCompressed(); setFromTriplets() gives it).
struct QpProblem {
  QpSparseMatrix H;   ///< n×n, the upper triangle only (diagonal included), ⪰ 0
  Eigen::VectorXd g;  ///< n
  QpSparseMatrix A;   ///< p×n, p ≥ 0; full row rank (rank-deficient rows cost accuracy)
  Eigen::VectorXd b;  ///< p
  QpSparseMatrix C;   ///< m×n, m ≥ 0
  Eigen::VectorXd l;  ///< m, lower bounds, −∞ where absent
  Eigen::VectorXd u;  ///< m, upper bounds, +∞ where absent; l ≤ u
};

/// How a solve ended. Anything but kSolved leaves the last iterate in the result.
enum class QpStatus {
  kNotRun,            ///< no solve yet
  kSolved,            ///< residuals and complementarity within QpOptions::tolerance
  kMaxIterations,     ///< QpOptions::max_iterations reached first
  kPrimalInfeasible,  ///< a Farkas certificate: no z satisfies the constraints (docs/qp.md)
  kDualInfeasible,    ///< a recession direction: the objective is unbounded below
  kNumericalError,    ///< a zero pivot, non-finite iterates or no progress of the step
  kBadInput,          ///< sizes, l > u, non-finite data, lower-triangle H entries, options
};
std::string_view ToString(QpStatus s);

/// How the KKT system of each iteration is factored (docs/qp.md, "KKT forms"). Both refine
/// against the same unregularized augmented matrix, so they give the same iterates to
/// rounding; they differ in cost.
enum class QpKktForm {
  /// The augmented (quasi-definite) matrix [Φ Ã'; Ã −E], ordered by AMD, factored by LDL.
  kAugmented,
  /// Φ = H + diag(simple-bound weights) + δ_p·I factored block by block (dense Cholesky of the
  /// connected components of H's pattern, each at most kMaxNormalEquationsBlock variables),
  /// and the Schur complement Y = ÃΦ⁻¹Ã' + E (SPD) ordered by AMD and factored by LDL. For an
  /// MPC QP Y is block tridiagonal with one block per stage. A problem whose H has a larger
  /// component is solved in the augmented form (QpResult::kkt_form says which was used).
  kNormalEquations,
  /// For problems without equality rows (p = 0; others are solved in the augmented form):
  /// the dual block eliminated, M = Φ + C_b'·W·C_b (SPD) with the general rows' weights W
  /// capped (QpOptions::condensed_weight_cap), ordered by AMD and factored by LDL. Meant for
  /// an MPC QP condensed to its inputs (BuildCondensedMpcQp: a small dense M).
  kCondensed,
};
std::string_view ToString(QpKktForm f);

/// The largest connected component of H's pattern the normal-equations form factors densely.
inline constexpr int kMaxNormalEquationsBlock = 32;

struct QpOptions {
  /// Iteration limit (each iteration: one numeric factorization, two solves).
  int max_iterations = 60;
  /// Converged when, relative to the data's scale, the equality and bound residuals, the dual
  /// residual and the complementarity s'λ are all ≤ this (docs/qp.md gives the scales).
  double tolerance = 1e-10;
  /// Certificates of infeasibility are accepted when they prove that every feasible point
  /// (primal infeasible) or every dual-feasible point (dual infeasible) has 1-norm ≥ 1/this.
  double infeasibility_tolerance = 1e-6;
  /// Static regularization δ of the KKT matrix (+δ on the z block, −δ on the others): makes
  /// it quasi-definite, so an LDL' factorization exists in any (AMD) order. Removed again by
  /// iterative refinement. Larger values failed on aircraft-sized MPC QPs (docs/qp.md). In the
  /// normal-equations form, only the −δ on the other blocks (E; the z block has δ_p).
  double regularization = 1e-12;
  /// The normal-equations form's δ_p on Φ (its δ on E is `regularization`): Φ's blocks are
  /// singular where H is (states without weight) and bounds are far, and Φ⁻¹ enters Y; δ_p
  /// trades the factor's accuracy against refinement's contraction. Larger values made the
  /// LTV-MPC's refinement cheaper but stopped a benchmark trajectory's QP from converging
  /// (docs/qp.md, "KKT forms"). Unused by the augmented form.
  double primal_regularization = 1e-12;
  /// A factorization that meets a zero pivot or a pivot of the wrong sign is retried with δ
  /// (and δ_p) multiplied by regularization_growth, at most max_regularization_retries times.
  int max_regularization_retries = 4;
  double regularization_growth = 100.0;
  /// At most this many refinement steps per KKT solve; they stop early when the residual
  /// of the unregularized system stops falling or is at rounding level.
  int max_refinement_steps = 10;
  /// Fraction of the distance to the boundary of s ≥ 0, λ ≥ 0 that a step may go (0 < · < 1).
  double step_fraction = 0.99;
  /// Warm start (SolveWarm): slacks and bound multipliers of the previous solution are raised
  /// to at least this before the first iteration, so the start is interior (> 0).
  double warm_start_floor = 0.1;
  /// The KKT form. The augmented form is the default, and what the optimal bound uses (the
  /// faster on its QPs, docs/performance.md); the LTV-MPC condenses its QP to its moves and
  /// uses kCondensed (LtvMpcOptions).
  QpKktForm kkt_form = QpKktForm::kAugmented;
  /// The condensed form's cap on the weight λ/s of a general row, relative to
  /// max(1, max_i H_ii): larger weights (active rows, up to 1e18) would cancel in the sums of
  /// M = Φ + C_b'WC_b; the cap is undone by the refinement against the exact KKT matrix
  /// (docs/qp.md, "KKT forms"). Unused by the other forms.
  double condensed_weight_cap = 1e12;

  /// "" when valid, else what is wrong (the solver's constructor throws with it).
  std::string Validate() const;
};

/// SuiteSparse calls made by a solve (the count test links a wrapper that counts them too).
/// The matrix counted is the augmented K or, in the normal-equations form, the Schur
/// complement Y (the dense Cholesky factors of Φ's small blocks are not counted).
struct QpFactorizations {
  int symbolic = 0;  ///< AMD ordering + ldl_symbolic: 1 when the pattern is new, else 0
  /// Numeric factorizations attempted: cold start point, one per iteration, and any retries;
  /// each an ldl_numeric call, except, in the normal-equations form, an attempt whose Φ block
  /// fails its dense Cholesky before Y is formed.
  int numeric = 0;
};

/// The outcome of a solve, owned by the solver (sized once per pattern).
struct QpResult {
  QpStatus status = QpStatus::kNotRun;
  std::string message;           ///< empty when solved, else what happened
  Eigen::VectorXd z;             ///< n, the last iterate (the solution when solved)
  Eigen::VectorXd y;             ///< p, multipliers of Az = b
  Eigen::VectorXd lambda;        ///< m, multipliers of the bounds: > 0 at u, < 0 at l
  double objective = 0.0;        ///< ½ z'Hz + g'z at z
  int iterations = 0;            ///< interior-point iterations
  double primal_residual = 0.0;  ///< max(‖Az − b‖∞, bound violation of Cz)
  double dual_residual = 0.0;    ///< ‖Hz + g + A'y + C'λ‖∞
  double complementarity = 0.0;  ///< s'λ summed over the bound sides
  bool warm_started = false;     ///< the solve started from the previous solution
  /// The KKT form used: QpOptions::kkt_form, or kAugmented when the normal equations were
  /// asked for but H has a connected component larger than kMaxNormalEquationsBlock, or the
  /// condensed form for a problem with equality rows.
  QpKktForm kkt_form = QpKktForm::kAugmented;
  /// The condensed form's cap on the weight λ/s of a general row, relative to
  /// max(1, max_i H_ii): larger weights (active rows, up to 1e18) would cancel in the sums of
  /// M = Φ + C_b'WC_b; the cap is undone by the refinement against the exact KKT matrix
  /// (docs/qp.md, "KKT forms"). Unused by the other forms.
  double condensed_weight_cap = 1e12;
  QpFactorizations factorizations;
};

/// Solves QPs of one sparsity pattern after another. Not thread-safe; one solver per thread.
/// Allocation: the first solve of a pattern (and any solve of a new pattern) allocates the
/// workspace, the AMD ordering and the factor; later solves of the same pattern allocate
/// nothing (tests/control/qp_test.cpp), except the message of a failed solve.
class QpSolver {
 public:
  /// @throws std::invalid_argument if options.Validate() is not empty.
  explicit QpSolver(QpOptions options = {});
  ~QpSolver();
  QpSolver(QpSolver&&) noexcept;
  QpSolver& operator=(QpSolver&&) noexcept;

  /// Solves from the default (cold) start point. Never throws: bad data ends kBadInput with
  /// the problem named in the message.
  const QpResult& Solve(const QpProblem& problem);
  /// Solves starting from the previous solve's iterate (z, y, bound multipliers, slacks) when
  /// the previous solve had the same pattern and ended kSolved; else as Solve().
  const QpResult& SolveWarm(const QpProblem& problem);

  const QpResult& result() const { return result_; }
  const QpOptions& options() const { return options_; }

 private:
  struct Workspace;
  const QpResult& Run(const QpProblem& problem, bool warm);
  QpStatus Iterate(Workspace* ws, QpResult* r) const;
  bool FactorWithRetries(Workspace* ws) const;

  QpOptions options_;
  QpResult result_;
  std::unique_ptr<Workspace> work_;  // pattern, KKT matrix, factor, iterates
};

/// Data of a linear MPC problem over Np steps (docs/qp.md, "MPC QP"):
///
///     min Σ_{k<Np} (x_k'Q x_k + 2 x_k'S u_k + u_k'R u_k) + x_Np'P x_Np
///     s.t. x_{k+1} = A x_k + B u_k,  u_min ≤ u_k ≤ u_max,  du_min ≤ u_k − u_{k−1} ≤ du_max,
///          x_min ≤ x_k ≤ x_max (k = 1…Np),
///
/// with x_0 the measured state and u_{−1} the input applied last (the rate bound of the first
/// move is relative to it). Entries of the bounds may be ±∞. S and the state bounds are
/// optional (empty: no cross term, no state bounds).
struct LinearMpcData {
  Eigen::MatrixXd A;       ///< nx×nx
  Eigen::MatrixXd B;       ///< nx×nu
  Eigen::MatrixXd Q;       ///< nx×nx symmetric ⪰ 0 (stage weight)
  Eigen::MatrixXd R;       ///< nu×nu symmetric ≻ 0
  Eigen::MatrixXd P;       ///< nx×nx symmetric ⪰ 0 (terminal weight)
  int horizon = 0;         ///< Np ≥ 1
  Eigen::VectorXd u_min;   ///< nu
  Eigen::VectorXd u_max;   ///< nu
  Eigen::VectorXd du_min;  ///< nu, per step
  Eigen::VectorXd du_max;  ///< nu, per step
  Eigen::MatrixXd S;       ///< nx×nu cross weight, or empty (none)
  /// nx each, or both empty (none): bounds on x_1…x_Np; a state gets rows only if one of
  /// its sides is finite.
  Eigen::VectorXd x_min;
  Eigen::VectorXd x_max;

  /// "" when the sizes and values are consistent, else what is wrong.
  std::string Validate() const;
};

/// The MPC problem as a QpProblem in z = [u_0, x_1, u_1, x_2, …, u_{Np−1}, x_Np]
/// (n = Np·(nu + nx)); A z = b are the Np·nx dynamics rows; C holds the Np·nu input rows,
/// then the Np·nu rate rows, then, for k = 1…Np, one row per bounded state. The objective
/// omits the constant x_0'Q x_0 (its x_0'S u_0 term is g's first entries, 2 S'x_0).
/// @param x0 nx, u_prev nu. Allocates (builds the matrices).
/// @throws std::invalid_argument if data.Validate() is not empty or x0, u_prev mis-sized.
QpProblem BuildLinearMpcQp(const LinearMpcData& data, const Eigen::VectorXd& x0,
                           const Eigen::VectorXd& u_prev);

/// Rewrites, in a problem built by BuildLinearMpcQp from the same data, the parts that depend
/// on x0 and u_prev (b's first nx rows, the first rate rows of l and u, g's first nu entries
/// when S is given). Allocates nothing.
void SetLinearMpcInitialState(const LinearMpcData& data, const Eigen::VectorXd& x0,
                              const Eigen::VectorXd& u_prev, QpProblem* problem);

/// Rewrites the values of H and A of a problem built by BuildLinearMpcQp from data of the same
/// sizes (with S given or not as then, the same horizon) from `data`'s A, B, Q, R, S, P: an
/// LTV sequence keeps the pattern, so the solver's symbolic analysis. Bounds and the parts
/// SetLinearMpcInitialState writes are not touched (call it after this). Allocates nothing.
/// @throws std::invalid_argument if the sizes do not match the problem's.
void UpdateLinearMpcMatrices(const LinearMpcData& data, QpProblem* problem);

/// The linear MPC problem condensed to its inputs (docs/qp.md, "Condensed MPC QP"): the states
/// eliminated through x_k = A^k·x0 + Σ_{j<k} A^{k−1−j}·B·u_j, so that z = [u_0, …, u_{Np−1}]
/// (n = Np·nu), H = 2·(Γ'Q̄Γ + R̄ + the cross terms) dense, no equality rows (p = 0), and C
/// the Np·nu input rows, the Np·nu rate rows (u_0 − u_prev: a simple row) and one row per
/// bounded state and step, Γ's row for it (the entries A^m·B can have by the patterns of A and
/// B, MpcPattern). Its objective omits
/// the constant terms of x0. QpKktForm::kCondensed factors its KKT systems.
/// Which entries of A and B may be nonzero over an LTV sequence (the condensed problem's
/// pattern follows from them).
struct MpcPattern {
  using Mask = Eigen::Array<bool, Eigen::Dynamic, Eigen::Dynamic>;
  Mask a;  ///< nx×nx
  Mask b;  ///< nx×nu
};

struct CondensedMpcQp {
  QpProblem problem;
  int nx = 0, nu = 0, horizon = 0;
  bool has_cross_term = false;
  Eigen::MatrixXd g_x0;           ///< n×nx: g = g_x0·x0
  int first_rate_row = 0;         ///< row of C of u_0's rate bound
  int first_state_row = 0;        ///< first state-bound row of C
  std::vector<int> state_row_index;  ///< per state-bound row: its state in the stacked x_1…x_Np
  /// The state bounds of those rows (set by the builder from x_min, x_max; a caller may
  /// rewrite them, e.g. per step, before SetCondensedMpcInitialState).
  Eigen::VectorXd state_lower, state_upper;
  // Work of the value update and the initial state (sized once by the builder).
  MpcPattern::Mask a_pattern, b_pattern;
  std::vector<Eigen::MatrixXd> power, e, w, t;  // A^k (k ≤ Np), A^m·B, W_j, W_j·B
  Eigen::MatrixXd aw, hessian;
};

/// Builds the condensed problem at x0, u_prev. `pattern`: the entries of A and B that later
/// updates may make nonzero (nullptr: those nonzero in data). Allocates.
/// @throws std::invalid_argument if data.Validate() is not empty, x0, u_prev or the pattern
///   mis-sized.
CondensedMpcQp BuildCondensedMpcQp(const LinearMpcData& data, const Eigen::VectorXd& x0,
                                   const Eigen::VectorXd& u_prev,
                                   const MpcPattern* pattern = nullptr);

/// Rewrites H, g_x0, the powers A^k and the state rows' entries from new A, B, Q, R, S, P
/// of the same sizes (the pattern kept: an LTV sequence keeps the solver's analysis). Bounds
/// and g are not touched (call SetCondensedMpcInitialState after it). Allocates nothing.
/// @throws std::invalid_argument if the sizes differ from the build's or A or B has a
///   nonzero where the built problem's had a zero.
void UpdateCondensedMpcMatrices(const LinearMpcData& data, CondensedMpcQp* condensed);

/// Rewrites g, the first rate rows' and the state rows' bounds (state_lower/upper minus the
/// free response A^k·x0 of their state) for a new x0, u_prev. Allocates nothing.
void SetCondensedMpcInitialState(const LinearMpcData& data, const Eigen::VectorXd& x0,
                                 const Eigen::VectorXd& u_prev, CondensedMpcQp* condensed);

/// Index of u_k (k < Np) and of x_k (1 ≤ k ≤ Np) in z, for nu inputs and nx states.
inline int MpcInputIndex(int k, int nx, int nu) { return k * (nu + nx); }
inline int MpcStateIndex(int k, int nx, int nu) { return (k - 1) * (nu + nx) + nu; }

}  // namespace icestab
