// SPDX-License-Identifier: GPL-3.0-or-later
#pragma once
/// @file Robustness margins of one frozen-time loop, broken at the plant inputs (δe, δt)
/// (docs/margins.md): loop-at-a-time gain, phase and delay margins per input channel with the
/// other loop closed, and balanced disk margins per channel and for simultaneous independent
/// perturbations of both channels (Seiler, Packard & Gahinet 2020).
///
/// The loop is a 2×2 transfer matrix L(s) = C (sI − A)⁻¹ B + D, signed so that closing it is
/// u = −L·u (return difference I + L, sensitivity S = (I + L)⁻¹). `ComposeLoop` builds it from
/// a plant and a state-space controller; `ArsLqrLoop` from the ARS-LQR designs of one frozen
/// time and a plant linearization.
/// Crossings are found exactly, by eigenvalue problems of the channel loop's order N in
/// p = s²: gain crossovers from the squared Hamiltonian of 1 − L(−s)L(s) (Van Loan's
/// square-reduced method), phase crossovers as the zeros of E(p) = c(pI − H²)⁻¹b, where
/// L(jω) = O(−ω²) + jω·E(−ω²); each refined by Newton's method on the frequency response.
/// Disk margins: the peak of max(|S_ii − ½|) and of μ(S − I/2) (closed form for two complex
/// scalar blocks) over a frequency grid placed on the closed-loop poles, S(jω) by back
/// substitution on the closed loop's real Schur form, each local peak refined by Brent's
/// method.

#include <Eigen/Core>
#include <array>
#include <complex>
#include <span>
#include <string>
#include <string_view>

#include "icestab/control/ars_lqr.hpp"
#include "icestab/control/dense_kernels.hpp"
#include "icestab/model/dynamics.hpp"

namespace icestab {

/// Largest order of a loop L(s) (plant states + controller states; AN-NDI's sampled loop with
/// both actuator lags has 13).
inline constexpr int kMaxMarginOrder = 14;
/// Largest number of plant outputs a composed controller reads (ARS-LQR reads [x; ẋ]).
inline constexpr int kMaxMarginOutputs = 12;
/// Frequencies of the disk-margin grid (the grid coarsens to fit).
inline constexpr int kMaxMarginGrid = 640;

using MarginMatrix =
    Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kMaxMarginOrder, kMaxMarginOrder>;
/// N×m input matrices, m ≤ 2.
using MarginInputMatrix =
    Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kMaxMarginOrder, 2>;
/// m×N output matrices, m ≤ 2.
using MarginOutputMatrix =
    Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, 2, kMaxMarginOrder>;

/// L(s) = C (sI − A)⁻¹ B + D: A N×N (N ≤ kMaxMarginOrder, N = 0 allowed: a pure gain),
/// B N×2, C 2×N, D 2×2. Input and output k are the plant input k (0: δe, 1: δt); the sign is
/// that of a negative-feedback loop (closed: u = −L·u).
struct LoopTransfer {
  MarginMatrix A;
  MarginInputMatrix B;
  MarginOutputMatrix C;
  Eigen::Matrix2d D = Eigen::Matrix2d::Zero();
};

enum class MarginStatus {
  kNotRun,
  kOk,
  kBadInput,    ///< sizes out of range or a non-finite entry; message says which
  kIllPosed,    ///< I + D (or 1 + D_jj of the loop closed beside a channel) is singular
  kEigenFailed,  ///< an eigenvalue iteration did not converge (margins not computed)
  /// ComputeDiscrete: Ad has an eigenvalue at z = −1 (I + Ad singular), where the bilinear
  /// map z = (1 + s)/(1 − s) has its pole; the margins are not computed
  kNyquistPole
};
std::string_view ToString(MarginStatus s);

/// Margins of one input channel, the other loop closed (loop-at-a-time).
struct ChannelMargins {
  double gm_low_db = 0.0;       ///< lower gain margin (dB, ≤ 0); −∞ when no crossing below 1
  double gm_high_db = 0.0;      ///< upper gain margin (dB, ≥ 0); +∞ when no crossing above 1
  double pm_deg = 0.0;          ///< phase margin (deg) at the crossover of least |PM|; +∞: none
  double wc = 0.0;              ///< that gain crossover frequency (rad/s); NaN when none
  double delay_margin_s = 0.0;  ///< min over gain crossovers of PM/ω (PM in [0, 2π)); +∞: none
  double disk_alpha = 0.0;  ///< balanced disk margin α = 1/max_ω |S_ii(jω) − ½|; 0: unstable
  double w_gm_low = 0.0;    ///< phase crossover of gm_low_db (rad/s); NaN when −∞
  double w_gm_high = 0.0;  ///< phase crossover of gm_high_db (rad/s); NaN when +∞; ∞ at s = ∞
  double disk_w = 0.0;     ///< frequency of the disk-margin peak (rad/s; ∞: at s = ∞)
  int n_gain_crossovers = 0;
  int n_phase_crossovers = 0;
};

/// Every margin of one loop. Channel 0 is δe (`e`), channel 1 δt (`t`).
/// For a sampled loop (MarginAnalyzer::ComputeDiscrete) every frequency is the physical one,
/// ω ∈ [0, π/T] (rad/s; π/T is z = −1, the Nyquist frequency, where "∞" stands for s = ∞ in
/// the continuous case), and the closed-loop fields speak of the unit circle (below).
struct LoopMargins {
  MarginStatus status = MarginStatus::kNotRun;
  std::string_view message;           ///< static text; empty when ok
  /// Continuous: every eigenvalue of A − B(I + D)⁻¹C has Re < 0. Discrete: every eigenvalue
  /// of Ad − Bd(I + Dd)⁻¹Cd has |z| < 1.
  bool closed_loop_stable = false;
  /// Continuous: max Re λ of the closed loop (1/s). Discrete: ln(max |z|)/T, the same
  /// quantity for the sampled closed loop (its continuous-time equivalent, 1/s).
  double closed_loop_abscissa = 0.0;
  ChannelMargins e;
  ChannelMargins t;
  /// Simultaneous balanced disk margin: α = 1 / max_ω μ(S(jω) − I/2), Δ = diag(δ1, δ2)
  /// complex; 0 when the closed loop is unstable.
  double disk_alpha = 0.0;
  double disk_gm_db = 0.0;   ///< 20·log10((2 + α)/(2 − α)); +∞ for α ≥ 2
  double disk_pm_deg = 0.0;  ///< 2·atan(α/2) in degrees
  double disk_w = 0.0;       ///< frequency of the μ peak (rad/s; ∞: at s = ∞)
};

struct MarginOptions {
  /// An eigenvalue λ of a crossing test is a candidate crossing when
  /// |Re λ| ≤ axis_tolerance·(|λ| + ‖test matrix‖·1e-10); candidates are then refined and
  /// kept only if the refinement converges, so this is generous by design.
  double axis_tolerance = 1e-5;
  /// A Markov parameter c·Aᵏ·b counts as zero below this fraction of ‖c·Aᵏ‖·‖b‖ (decides
  /// the relative degree of L(s) − L(−s) for its zeros).
  double markov_tolerance = 1e-11;
  /// Newton refinement of a crossing stops when the residual (ln|L| for gain crossovers, the
  /// phase distance to the real axis in rad for phase crossovers) is below this.
  double crossing_tolerance = 1e-12;
  int max_newton_steps = 30;  ///< Newton steps per crossing before it is dropped
  /// A real negative L(0) larger than this in modulus is read as a pole at s = 0, not as a
  /// phase crossover at ω = 0: rounding leaves an integrator's pole some ε off the axis (after
  /// a zero-order hold and the bilinear map, z = 1 becomes s ≈ ±1e-16), where L(0) ≈ 1e14 of
  /// either sign would report a lower gain margin near −280 dB. 1e10 is −200 dB.
  double pole_gain = 1e10;
  /// Points per decade of the disk-margin frequency grid (which also holds every
  /// closed-loop pole's frequency).
  int grid_points_per_decade = 10;
  /// Relative frequency tolerance of the refined disk-margin peaks (Brent's method in ln ω).
  double peak_tolerance = 1e-8;
  /// Compute the disk margins (false: the loop-at-a-time margins only; the disk fields are
  /// then NaN).
  bool disk_margins = true;
  /// Returns the first problem, empty when valid.
  std::string Validate() const;
};

/// A read-only matrix argument of any storage (no copy).
using MatrixArg = const Eigen::Ref<const Eigen::MatrixXd>&;

/// Plant ẋ = A x + B u, y = Cp x + Dp u and controller ẋc = Ac xc + Bc y, u_c = Cc xc + Dc y,
/// joined at the plant inputs: L maps u to −u_c,
///   A_L = [[A, 0], [Bc Cp, Ac]], B_L = [B; Bc Dp], C_L = −[Dc Cp, Cc], D_L = −Dc Dp.
/// @param A n×n, B n×2, Cp p×n, Dp p×2, Ac nc×nc, Bc nc×p, Cc 2×nc, Dc 2×p with
///   n + nc ≤ kMaxMarginOrder, p ≤ kMaxMarginOutputs (nc = 0 allowed: a static controller).
/// @returns kOk, or kBadInput (sizes, non-finite entries) with `out` untouched. No allocation.
MarginStatus ComposeLoop(MatrixArg A, MatrixArg B, MatrixArg Cp, MatrixArg Dp, MatrixArg Ac,
                         MatrixArg Bc, MatrixArg Cc, MatrixArg Dc, LoopTransfer* out);

/// The bilinear (Tustin, unit-period) image of a sampled loop: with z = (1 + s)/(1 − s), which
/// maps the unit circle onto the imaginary axis (z = e^{jθ} ↔ s = j·tan(θ/2)) and |z| < 1 onto
/// Re s < 0, L̃(s) = L((1 + s)/(1 − s)) = Cd (zI − Ad)⁻¹ Bd + Dd is the continuous loop
///   A = (I + Ad)⁻¹(Ad − I) = I − 2(I + Ad)⁻¹,  B = √2 (I + Ad)⁻¹ Bd,  C = √2 Cd (I + Ad)⁻¹,
///   D = Dd − Cd (I + Ad)⁻¹ Bd,
/// whose response on the axis is that of L on the unit circle: L̃(jν) = L(e^{jωT}) with
/// ωT = 2·atan(ν) (docs/margins.md, "Sampled loops").
/// @param discrete Ad N×N, Bd N×2, Cd 2×N, Dd 2×2 (as LoopTransfer; N = 0 allowed).
/// @returns kOk, kBadInput (sizes, non-finite entries) or kNyquistPole (I + Ad singular to
///   working precision: an eigenvalue at z = −1); `out` untouched unless kOk. No allocation.
MarginStatus BilinearLoop(const LoopTransfer& discrete, LoopTransfer* out);

/// Largest order of a system discretized by ZeroOrderHold.
inline constexpr int kMaxHoldOrder = 12;
/// Largest number of held inputs of ZeroOrderHold.
inline constexpr int kMaxHoldInputs = 4;
using HoldStateMatrix =
    Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kMaxHoldOrder, kMaxHoldOrder>;
using HoldInputMatrix =
    Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kMaxHoldOrder, kMaxHoldInputs>;

/// Zero-order-hold discretization of ẋ = A x + B u over one period T with u held:
///   x[k+1] = Φ x[k] + Γ u[k],  [[Φ, Γ], [0, I]] = exp([[A, B], [0, 0]]·T)
/// (Van Loan 1978; Padé scaling and squaring, Eigen's MatrixExponential).
/// @param A n×n, B n×m (n ≤ kMaxHoldOrder, m ≤ kMaxHoldInputs), T > 0 (s).
/// @returns false (Φ, Γ untouched) for sizes out of range, T ≤ 0 or a non-finite entry or
///   result. No allocation; thread-safe.
bool ZeroOrderHold(MatrixArg A, MatrixArg B, double T, HoldStateMatrix* Phi,
                   HoldInputMatrix* Gamma);

/// Where the ARS-LQR servo's ẋ comes from when the loop is broken at the plant inputs.
enum class XdotSignal {
  /// ẋ is the plant's rate (a perturbation at the plant inputs reaches it): the loop is then
  /// K̄(sI − Ā)⁻¹B̄ of the LQR design when the plant is the design model. Default.
  kMeasured,
  /// ẋ = A x + B δ_cmd evaluated by the controller from its own commands.
  kModel,
};

/// The whole implemented ARS-LQR controller of one frozen time around the plant (A, B):
/// controls δ = [δe, δt] are integrators, δ̇ = μ = −K̄z̄, z̄ = [ỹ; ẋ] (Eqs. 40–43, 55).
/// kFull: one design (n_out = 2, n_plant = 5, n_in = 2), ỹ = C x with C read from Ā's top
/// rows. kSequential: the velocity, outer and inner designs (docs/controller.md): δṫ from
/// [ũ, u̇], the outer loop's q̇_cmd (its q row) from [h̃, ḣ, θ̇], δė from [q − q_cmd, ẇ, q̇];
/// q_cmd is a controller state (w_cmd is never fed back, so it is left out).
/// Loop states [x (5); δe; δt (; q_cmd)].
/// @param designs one (kFull) or three (kSequential) LoopDesign, as ArsLqrController::design.
/// @param A, B the plant linearization at this frozen time (the design model, or another).
/// @param actuator_tau the plant's actuator lags on [δe, δt] (s; 0: none): each adds a lag
///   state to the plant, and the loop is broken at the actuator commands. A full-structure
///   design that models them (ArsLqrOptions::actuator_tau_s, the same lags) reads their rates
///   too; a sequential one that models them does not fit (kBadInput).
/// @returns kOk, or kBadInput (design sizes do not fit the structure, non-finite entries).
/// No allocation.
MarginStatus ArsLqrLoop(ServoStructure structure, std::span<const LoopDesign> designs,
                        const StateMatrix& A, const InputMatrix& B, XdotSignal xdot,
                        LoopTransfer* out,
                        const std::array<double, kNumControls>& actuator_tau = {0.0, 0.0});

/// The recorded margins of one frozen time, by their file names (issue 14; frozen.csv, the
/// store, --dump-frozen): gm_low_db_e, gm_high_db_e, pm_deg_e, wc_e, delay_margin_s_e, the same
/// with _t, disk_alpha_e, disk_alpha_t, disk_alpha, disk_gm_db, disk_pm_deg.
/// `visit(const char* name, double& or const double& value)`.
inline constexpr int kNumRecordedMargins = 15;
template <typename Margins, typename Visit>
void VisitRecordedMargins(Margins& m, Visit&& visit) {
  static constexpr const char* kNames[2][5] = {
      {"gm_low_db_e", "gm_high_db_e", "pm_deg_e", "wc_e", "delay_margin_s_e"},
      {"gm_low_db_t", "gm_high_db_t", "pm_deg_t", "wc_t", "delay_margin_s_t"}};
  int k = 0;
  for (auto* c : {&m.e, &m.t}) {
    visit(kNames[k][0], c->gm_low_db);
    visit(kNames[k][1], c->gm_high_db);
    visit(kNames[k][2], c->pm_deg);
    visit(kNames[k][3], c->wc);
    visit(kNames[k][4], c->delay_margin_s);
    ++k;
  }
  visit("disk_alpha_e", m.e.disk_alpha);
  visit("disk_alpha_t", m.t.disk_alpha);
  visit("disk_alpha", m.disk_alpha);
  visit("disk_gm_db", m.disk_gm_db);
  visit("disk_pm_deg", m.disk_pm_deg);
}

/// Workspace computing the margins of loops (one per thread; not thread-safe itself).
/// Compute allocates nothing (its workspace is bounded and made with the analyzer).
class MarginAnalyzer {
 public:
  /// Throws std::invalid_argument when options.Validate() is not empty.
  explicit MarginAnalyzer(const MarginOptions& options = {});

  /// All margins of `loop`. Bad input and numerical trouble are statuses in the result (the
  /// margins are then not meaningful). The reference stays valid until the next call.
  const LoopMargins& Compute(const LoopTransfer& loop);

  /// All margins of the sampled loop L(z) = Cd (zI − Ad)⁻¹ Bd + Dd (`discrete_loop`, signed
  /// as LoopTransfer) with sample period T: the unit circle z = e^{jωT}, ω ∈ [0, π/T], takes
  /// the place of the imaginary axis. Computed exactly as Compute of the bilinear image
  /// (BilinearLoop), whose gain, phase and disk margins are those of L(z); the frequencies
  /// (wc, w_gm_low, w_gm_high, disk_w) are mapped back, ω = (2/T)·atan(ν) (the Nyquist
  /// frequency π/T for ν = ∞), and the delay margin is min over gain crossovers of PM/ω with
  /// the physical ω (s): exact for delays of whole samples, e^{−jωτ} = z^{−τ/T}.
  /// @param T sample period (s), > 0 and finite (else kBadInput).
  /// kNyquistPole when Ad has an eigenvalue at z = −1. No allocation.
  const LoopMargins& ComputeDiscrete(const LoopTransfer& discrete_loop, double T);

 private:
  using Complex = std::complex<double>;
  using ComplexMatrix =
      Eigen::Matrix<Complex, Eigen::Dynamic, Eigen::Dynamic, 0, kMaxMarginOrder, kMaxMarginOrder>;
  using ComplexRhs = Eigen::Matrix<Complex, Eigen::Dynamic, Eigen::Dynamic, 0, kMaxMarginOrder, 2>;
  using SchurEigenvalues = Eigen::Matrix<Complex, Eigen::Dynamic, 1, 0, kMaxSchurOrder, 1>;

  /// A system in Hessenberg coordinates: H = U'AU upper Hessenberg, B̃ = U'B, C̃ = CU.
  struct Hessenberg {
    MarginMatrix H;
    MarginInputMatrix B;
    MarginOutputMatrix C;
    Eigen::Matrix2d D = Eigen::Matrix2d::Zero();  ///< top-left m×m used
  };
  /// A scalar frequency response with its derivative in ω.
  struct Response {
    Complex value;
    Complex d_dw;
  };
  /// The disk-margin quantities at one frequency: μ(S − I/2), |S_11 − ½|, |S_22 − ½|.
  using DiskValues = std::array<double, 3>;

  MarginStatus CheckInput(const LoopTransfer& loop);
  bool ClosedLoopSpectrum(const LoopTransfer& loop);
  MarginStatus ChannelLoop(const LoopTransfer& loop, int channel, Hessenberg* out) const;
  void ToHessenberg(Hessenberg* sys) const;
  bool FactorShifted(const MarginMatrix& H, double w);
  void SolveShifted(int column);
  bool EvaluateSiso(const Hessenberg& sys, double w, Response* r);
  bool EvaluateDisk(double w, DiskValues* v);
  static DiskValues DiskValuesOf(const Eigen::Matrix2cd& S);
  bool GainCrossovers(const Hessenberg& siso, ChannelMargins* m);
  bool PhaseCrossovers(const Hessenberg& siso, ChannelMargins* m);
  int PhaseTestRelativeDegree(const Hessenberg& siso, double* markov);
  int ZeroDynamicsMatrix(const Hessenberg& siso, int rho, double markov);
  void PvlReduce(int n);
  void SquaredAxisCrossings(const Hessenberg& siso, bool phase, int n, double norm);
  void ConsiderGain(double k, double w, ChannelMargins* m) const;
  bool RefineCrossing(const Hessenberg& siso, bool phase, double* w, Complex* value);
  bool Eigenvalues(int n);
  int BuildDiskGrid();
  bool DiskMargins();
  double RefinePeak(int quantity, double w_lo, double w_mid, double w_hi, double f_mid,
                    double* w_peak);
  void SetDiskMargins(double alpha);
  /// The physical frequency of a crossing at ν on the analysed axis: ν itself for a
  /// continuous loop, (2/T)·atan(ν) for a sampled one (sample_period_ = T > 0).
  double PhysicalFrequency(double nu) const;

  MarginOptions options_;
  LoopMargins result_;
  Hessenberg sensitivity_;          // S = (I + L)⁻¹ in the closed loop's real Schur coordinates
  double sensitivity_scale_ = 0.0;  // max |T_ij| of sensitivity_.H
  Hessenberg siso_;                 // the current channel loop
  ComplexMatrix lu_;                // factors of (jωI − H), Hessenberg LU
  std::array<Complex, kMaxMarginOrder> lu_multiplier_{};
  std::array<bool, kMaxMarginOrder> lu_swapped_{};
  int lu_n_ = 0;
  ComplexRhs rhs_;
  SchurMatrix schur_T_, schur_Z_;  // eigenvalue workspace (crossing tests, closed loop)
  SchurEigenvalues eig_;
  SchurEigenvalues closed_eig_;  // closed-loop eigenvalues (disk grid)
  SchurMatrix work_, basis_;     // crossing-test assembly
  MarginMatrix square_;          // F (gain test) or P = H² (phase test)
  Eigen::Matrix<double, 1, kMaxMarginOrder> markov_row_, next_row_;  // c·Hᵏ
  std::array<double, kMaxMarginGrid> grid_{};
  std::array<DiskValues, kMaxMarginGrid> grid_values_{};
  std::array<double, kMaxSchurOrder> crossings_{};         // refined crossings of one test
  std::array<Complex, kMaxSchurOrder> crossing_values_{};  // L(jω) at each
  int n_crossings_ = 0;
  double sample_period_ = 0.0;  // T of the loop being analysed; 0: continuous
  LoopTransfer bilinear_;       // ComputeDiscrete: the bilinear image of the sampled loop
};

}  // namespace icestab
