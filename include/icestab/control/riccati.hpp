// SPDX-License-Identifier: GPL-3.0-or-later
#pragma once
/// @file Continuous algebraic Riccati equation (CARE) for the frozen-time LQR designs of
/// ARS-LQR (paper Eq. 47; Eq. 54 is the same equation with A + ΛI):
///
///     A'P + PA − P·B·R⁻¹·B'·P + Q = 0,     K = R⁻¹B'P,
///
/// for small dense systems (n ≤ kMaxCareStates, m ≤ kMaxCareInputs). Cold path: Laub's
/// Schur method on the balanced Hamiltonian, then Newton–Kleinman refinement; warm path:
/// Newton–Kleinman from a previous gain. Steps reuse a factorisation already at hand where
/// it contracts (chord steps: the Hamiltonian's stable block, Kleinman's Schur form). Method,
/// scaling, tolerances and measured accuracy are in docs/riccati.md.

#include <complex>
#include <limits>
#include <string>
#include <string_view>

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <Eigen/Eigenvalues>
#include <Eigen/LU>

#include "icestab/control/dense_kernels.hpp"

namespace icestab {

inline constexpr int kMaxCareStates = 16;  ///< largest n (the servo-augmented model has 7)
inline constexpr int kMaxCareInputs = 4;   ///< largest m (the aircraft has 2)

/// n×n, bounded so that nothing is allocated on the heap.
using CareStateMatrix =
    Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kMaxCareStates, kMaxCareStates>;
/// n×m (B).
using CareInputMatrix =
    Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kMaxCareStates, kMaxCareInputs>;
/// m×n (K).
using CareGainMatrix =
    Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kMaxCareInputs, kMaxCareStates>;
/// m×m (R).
using CareWeightMatrix =
    Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kMaxCareInputs, kMaxCareInputs>;
/// n eigenvalues.
using CareEigenvalues =
    Eigen::Matrix<std::complex<double>, Eigen::Dynamic, 1, 0, kMaxCareStates, 1>;

struct CareOptions {
  /// Scale the problem before the Schur method: G and Q to equal norm (a power-of-4 factor σ)
  /// and a symplectic diagonal balancing diag(D⁻¹, D) of the Hamiltonian with powers of 2
  /// (the state transformation x = D·x̃). Both are exact in binary arithmetic.
  bool balance = true;
  /// Q and R count as symmetric if max|X − X'| ≤ symmetry_tolerance · max|X|.
  double symmetry_tolerance = 1e-10;
  /// A Hamiltonian eigenvalue λ lies on the imaginary axis if |Re λ| ≤ this · ‖H‖_F
  /// (balanced H). Kept small: the paper's weights give closed-loop modes at ~1e-6·‖H‖, and
  /// a defective axis eigenvalue split by rounding (~√eps) is caught by the U11 and residual
  /// checks and then diagnosed (PBH tests) instead.
  double axis_tolerance = 1e-14;
  /// Newton–Kleinman stops when the relative residual (balanced problem) is ≤ this, or
  /// when a step no longer reduces it. 1e-14 is a few roundings of the residual itself.
  double residual_tolerance = 1e-14;
  /// The closed-loop Schur form for closed_loop_eigenvalues and κ is taken from the last
  /// Newton linearisation Ac₀ = As − Gs·P₀ (balanced) instead of a fresh QR when the returned
  /// P changes it by ‖Ac − Ac₀‖_F ≤ this·‖Ac‖_F: the eigenvalues are then exact for A − BK
  /// plus a perturbation of at most this relative size on top of the QR's own backward error
  /// (docs/riccati.md). eps; 0 always recomputes. At most 1e-12.
  double schur_reuse_tolerance = std::numeric_limits<double>::epsilon();
  /// Chord steps (docs/riccati.md "Fourth round"): a Newton correction may be solved with
  /// the Schur basis the solver already has instead of a new QR of A − GP — the reordered
  /// Hamiltonian's stable block T11 (similar to A − GP through U11) after the Schur method,
  /// the last linearisation's Schur form after a Newton step — when the balanced residual is
  /// at most this. A chord step is kept only if it lowers the residual, and the next step is
  /// a chord step only if it lowered it at least 100-fold; otherwise full Newton steps take
  /// over. Acceptance (residual_tolerance, certification from the returned K) is unchanged.
  /// 0 disables chord steps.
  double chord_residual = 1e-6;
  /// Seed the QR iteration of each closed-loop Schur form with the eigenvalues of the
  /// nearest Schur form at hand (the previous solve's closed loop for Kleinman's step, the
  /// previous step's form, T11 for the cold path): fewer sweeps, the same backward-stable
  /// result (RealSchurInPlace's shift_hints).
  bool shift_hints = true;
  /// Newton steps after the Schur solution (cold path).
  int max_refinement_iterations = 4;
  /// Newton steps from the warm-start gain (warm path).
  int max_newton_iterations = 20;
  /// The warm path falls back to the cold path when A − BK0 is not stable or Newton does
  /// not converge; false reports kNotConverged / kNotStabilizable-free failure instead.
  bool warm_fallback_to_cold = true;
  /// A final relative residual (original coordinates) above this gives kNotConverged.
  double acceptable_residual = 1e-8;
  /// A Riccati condition estimate (CareResult::condition_estimate) above this gives
  /// kIllConditioned, P returned anyway. Off by default: the normwise estimate is pessimistic
  /// for the paper's weights (servo-augmented systems reach 1e15 with residuals of 1e-16).
  double max_condition_estimate = std::numeric_limits<double>::infinity();
  /// cond₁(U11) above this is "U11 singular": the stable subspace is not a graph.
  double max_u11_condition = 1e15;
  /// Diagnosis of a failed solve (PBH tests, balanced problem): a mode λ of A counts as
  /// uncontrollable (unobservable) if σ_min([A − λI, BL⁻ᵀ]) (σ_min([A − λI; Q])) ≤ this ·
  /// (‖A‖_F + ‖BL⁻ᵀ‖_F (‖Q‖_F) + |λ|), R = LL'.
  double pbh_tolerance = 1e-10;

  /// Empty when valid, else every problem found.
  std::string Validate() const;
};

enum class CareStatus {
  kNotRun,                         ///< no solve yet
  kOk,                             ///< stabilizing P found, residual and conditioning fine
  kNotStabilizable,                ///< a mode with Re λ ≥ 0 is uncontrollable
  kNotDetectable,                  ///< a mode on the imaginary axis is unobservable via Q
  kHamiltonianEigenvalueOnAxis,    ///< H has an eigenvalue on iℝ for another reason
  kIllConditioned,                 ///< U11 singular, reordering rejected, or κ too large
  kNotConverged,                   ///< QR iteration or Newton failed, or residual too large
  kBadInput,                       ///< shapes, non-finite entries, Q or R not symmetric, R ⊁ 0
};
std::string_view ToString(CareStatus s);

enum class CarePath { kNone, kCold, kWarm };
std::string_view ToString(CarePath p);

/// Outcome of one solve; owned by the solver and overwritten by the next solve.
struct CareResult {
  CareStatus status = CareStatus::kNotRun;
  std::string message = "not run";
  CarePath path = CarePath::kNone;  ///< the path that produced P (kCold after a fallback)
  bool warm_start_rejected = false; ///< SolveWarm fell back to the cold path
  CareStateMatrix P;                ///< n×n, symmetric; filled for kOk, kIllConditioned, kNotConverged
  CareGainMatrix K;                 ///< m×n, K = R⁻¹B'P
  /// λ(A − BK) of the returned K, from a real Schur form; n entries.
  CareEigenvalues closed_loop_eigenvalues;
  /// ‖A'P + PA − PGP + Q‖_F / (‖A'P‖_F + ‖PA‖_F + ‖PGP‖_F + ‖Q‖_F), G = BR⁻¹B', in the
  /// caller's coordinates.
  double relative_residual = std::numeric_limits<double>::quiet_NaN();
  /// The same relative residual for the balanced problem the solver worked on.
  double balanced_residual = std::numeric_limits<double>::quiet_NaN();
  /// Riccati condition estimate of the balanced problem (Byers 1985 with the bounds
  /// ‖Θ‖ ≤ 2‖Ω⁻¹‖‖P‖, ‖Π‖ ≤ ‖Ω⁻¹‖‖P‖²):
  ///   κ = ‖Ω⁻¹‖·(‖Q‖_F + 2‖A‖_F‖P‖_F + ‖G‖_F‖P‖_F²) / ‖P‖_F,
  /// Ω(X) = Ac'X + XAc, Ac = A − GP, ‖Ω⁻¹‖ taken as ‖Ω⁻¹(I)‖_F (≥ the exact 2-norm value,
  /// by at most √n). Relative error of P ≲ κ·eps. 0 when P = 0.
  double condition_estimate = std::numeric_limits<double>::quiet_NaN();
  /// cond₁(U11) of the stable Schur basis (cold path only, else NaN).
  double u11_condition = std::numeric_limits<double>::quiet_NaN();
  int newton_iterations = 0;  ///< Newton–Kleinman steps taken (both paths), chord steps included
  int chord_iterations = 0;   ///< of which chord steps (CareOptions::chord_residual)
  /// The eigenvalues and κ came from the last Newton linearisation's Schur form
  /// (CareOptions::schur_reuse_tolerance), not from a fresh QR of A − BK.
  bool final_schur_reused = false;

  bool ok() const { return status == CareStatus::kOk; }
};

/// Workspace for solving CAREs, one per thread: every buffer is bounded-size and lives in
/// the object, so Solve/SolveWarm allocate nothing (the message buffer is reserved in the
/// constructor). Not thread-safe; distinct objects are independent.
class CareSolver {
 public:
  /// @throws std::invalid_argument if options.Validate() is not empty.
  explicit CareSolver(const CareOptions& options = {});

  /// Cold solve of A'P + PA − PBR⁻¹B'P + Q = 0 (paper Eq. 47).
  /// @param A n×n, B n×m, Q n×n symmetric (normally ⪰ 0), R m×m symmetric ≻ 0;
  ///   1 ≤ n ≤ 16, 1 ≤ m ≤ 4. Any column-major dense Eigen matrix binds without a copy
  ///   (fixed, bounded or dynamic size); expressions or row-major inputs are copied into a
  ///   MatrixXd by Eigen::Ref and do allocate.
  /// @returns the result (valid until the next solve): status kOk with the stabilizing P and
  ///   K, or a failure status with a message. Never throws for numerical trouble.
  const CareResult& Solve(const Eigen::Ref<const Eigen::MatrixXd>& A,
                          const Eigen::Ref<const Eigen::MatrixXd>& B,
                          const Eigen::Ref<const Eigen::MatrixXd>& Q,
                          const Eigen::Ref<const Eigen::MatrixXd>& R);

  /// Warm solve: Newton–Kleinman from the gain K0 (m×n, e.g. the previous frozen time's K)
  /// when A − BK0 is stable, else (or if Newton does not converge) the cold path with
  /// warm_start_rejected = true. Same arguments and guarantees as Solve.
  const CareResult& SolveWarm(const Eigen::Ref<const Eigen::MatrixXd>& A,
                              const Eigen::Ref<const Eigen::MatrixXd>& B,
                              const Eigen::Ref<const Eigen::MatrixXd>& Q,
                              const Eigen::Ref<const Eigen::MatrixXd>& R,
                              const Eigen::Ref<const Eigen::MatrixXd>& K0);

  const CareResult& result() const { return result_; }
  const CareOptions& options() const { return options_; }

 private:
  using Vec = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, kMaxCareStates, 1>;

  bool Prepare(const Eigen::Ref<const Eigen::MatrixXd>& A,
               const Eigen::Ref<const Eigen::MatrixXd>& B,
               const Eigen::Ref<const Eigen::MatrixXd>& Q,
               const Eigen::Ref<const Eigen::MatrixXd>& R,
               const Eigen::Ref<const Eigen::MatrixXd>* K0);
  void ComputeScaling();
  void ApplyPreviousScaling();  // warm path: σ and D of the previous successful solve
  void SolveCold();
  enum class NewtonOutcome { kConverged, kStagnated, kMaxIterations, kUnstable, kSchurFailed };
  NewtonOutcome NewtonSteps(int max_steps, bool from_gain);
  // Relative residual of A'P + PA − PWW'P + Q (A, W, Q given; leaves A'P in work1_ and
  // PWW'P in work2_); BalancedResidual is it for As, Ws, Qs.
  double ResidualOf(const CareStateMatrix& A, const CareInputMatrix& W, const CareStateMatrix& Q,
                    double q_norm, const CareStateMatrix& P, CareStateMatrix& residual);
  double BalancedResidual(const CareStateMatrix& P, CareStateMatrix& residual);
  // Warm path: Kleinman's step and its chord steps in the Schur coordinates of A − BK0.
  bool KleinmanInSchurCoordinates(int max_steps, int& steps);
  // Schur of Ac_ into Tc_ (and Uc_ if want_vectors): 0 stable, 1 unstable, 2 failed.
  int SchurOfClosedLoop(bool want_vectors);
  // Schur form of Ac(Ps_) for the eigenvalues and κ: reuses Tc_ when Ac_ is close enough
  // (CareOptions::schur_reuse_tolerance), else a fresh QR without vectors. Same returns.
  int FinalSchurOfClosedLoop();
  // Ac'X + XAc = C via Tc_ and the basis: Ac = Uc·Tc·Uc' (Uc orthogonal), or for the
  // Hamiltonian basis (basis_orthogonal_ false) Ac = U11·T11·U11⁻¹ with U11 in Uc_, U11⁻¹ in
  // Wc_ (Ac'X + XAc = C ⇔ T11'(U11'XU11) + (U11'XU11)T11 = U11'CU11).
  void SolveLyapunovInPlace(LyapunovMatrix& C);
  void UpdateShiftHints();  // hints_ ← λ(Tc_)
  void Finish();
  void UnscaleAndGain();
  bool PolishInOriginalCoordinates();
  void Diagnose(CareStatus fallback, const char* what);
  void Fail(CareStatus status, const char* format, ...);
  void ResetResult();

  CareOptions options_;
  CareResult result_;
  int n_ = 0, m_ = 0;

  // Caller's problem (copied) and the Cholesky factor R = LL'; W = B·L⁻ᵀ so G = WW'.
  CareStateMatrix A_, Q_;
  CareInputMatrix B_, W_;
  CareWeightMatrix R_;
  Eigen::LLT<CareWeightMatrix> llt_;
  CareGainMatrix K0_;   // warm-start gain as given
  CareGainMatrix V_;    // balanced gain factor: Bs·K = Ws·V, K'RK/σ = V'V (V = L'K·D/√σ)
  CareGainMatrix work_mn_;

  // Balanced problem: As = D⁻¹AD, Ws = √σ·D⁻¹W, Gs = WsWs', Qs = DQD/σ; Ps = DPD/σ.
  double sigma_ = 1.0;
  bool scaling_reusable_ = false;  // σ, D of the last solve succeeded and may serve again
  int scaled_n_ = 0;
  Vec d_;
  CareStateMatrix As_, Gs_, Qs_, Ps_;
  double qs_norm_ = 0.0;       // ‖Qs‖_F, valid while qs_norm_valid_ (cleared where Qs_ is set)
  bool qs_norm_valid_ = false;
  CareInputMatrix Ws_;

  // Hamiltonian and its ordered Schur form.
  SchurMatrix H_, T_, U_;
  Eigen::PartialPivLU<CareStateMatrix> u11_lu_;

  // Newton–Kleinman / Bartels–Stewart workspace.
  LyapunovMatrix Ac_, Tc_, Uc_, Wc_, Y_;
  // Tc_ with Uc_ (and Wc_) is a basis for chord steps: Ac(Ps_) ≈ the matrix it factors.
  bool chord_basis_ = false;
  bool basis_orthogonal_ = true;
  // Shift hints for the next closed-loop QR (CareOptions::shift_hints): λ(Tc_) whenever Tc_
  // holds a Schur form (set together with it; Finish reports them as the closed-loop
  // eigenvalues), or the previous solve's λ(A − BK) at the start of a warm solve.
  CareEigenvalues hints_;
  // KleinmanInSchurCoordinates: Â, Q̂, P̂, R̂(P̂), Ŵ, V̂.
  CareStateMatrix Ah_, Qh_, Ph_, Rh_;
  CareInputMatrix Wh_;
  CareGainMatrix Vh_;
  LyapunovFactors lyapunov_factors_;  // of Tc_ for the chord steps in Schur coordinates
  CareStateMatrix residual_, residual_new_, P_new_, work1_, work2_;
  double closed_loop_max_real_ = 0.0;  // of Tc_
  bool tc_valid_ = false;  // Tc_ is the Schur form of Ac_ (this solve)
  CareInputMatrix work_nm_;
  double balanced_residual_ = 0.0;
  // work1_ = As'·Ps_, work2_ = Ps_·Gs·Ps_, residual_ = Res(Ps_) and balanced_residual_ belong
  // to the current Ps_ (set by NewtonSteps; UnscaleAndGain then needs no new evaluation).
  bool pieces_of_ps_ = false;

  Eigen::EigenSolver<CareStateMatrix> diagnosis_eigen_;
};

}  // namespace icestab
