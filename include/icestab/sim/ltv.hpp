// SPDX-License-Identifier: GPL-3.0-or-later
#pragma once
/// @file The time-varying closed loop along a run (docs/ltv.md): what the transition matrix of
/// the variational system does over the whole run and over sliding windows, and a certificate
/// ‖Φ(t, s)‖₂ ≤ c·e^{r(t − s)} for every s ≤ t on the step grid, proven from a switched quadratic
/// Lyapunov function with the exact one-step contraction factors.
///
/// LtvAnalyzer is fed, step by step, the step's transition matrix M_k = Φ(t_{k+1}, t_k) and
/// ∫ tr J dt over it, and at each redesign (gain change) the frozen-time Jacobian J of the new
/// loop, from which it makes the metric P of V = zᵀPz. It knows nothing of aircraft: any linear
/// time-varying system integrated by the caller fits (the tests use the Markus–Yamabe system).
/// One per run; allocates in its constructor only (for runs of up to kMaxReservedRecords steps,
/// sim/record_limits.hpp; a longer run's per-step record grows as it goes).

#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace icestab {

/// Largest state of the variational closed loop: [h, w, q, θ, u, δe, δt, w_cmd, q_cmd, δe_a, δt_a].
inline constexpr int kMaxLtvStates = 11;
using LtvMatrix =
    Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kMaxLtvStates, kMaxLtvStates>;
using LtvVector = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, kMaxLtvStates, 1>;

/// `[analysis]` keys of the time-varying analysis (docs/campaign-format.md).
struct LtvOptions {
  double window_s = 10.0;         ///< analysis.ltv_window_s: window length W (s)
  double window_stride_s = 1.0;   ///< analysis.ltv_window_stride_s: a window starts every … s
  /// The frozen metric at a redesign solves (J − σI)ᵀP + P(J − σI) = −I with
  /// σ = shift·α(J) when the frozen abscissa α(J) < 0 (a rate asked of V that the frozen loop
  /// has), σ = α(J) + floor otherwise. Any positive definite P is sound; σ sets how tight.
  double lyapunov_shift = 0.5;
  double unstable_floor = 0.01;   ///< 1/s, see lyapunov_shift
  std::string Validate() const;
};

/// One window's growth: σ_max(Φ(t + W, t)).
struct LtvWindow {
  double t_s = 0.0;       ///< window start
  double log_growth = 0.0;  ///< ln σ_max(Φ(t + W, t))
};

/// What a run's variational closed loop did (names as in summary.json and runs.csv).
struct LtvSummary {
  bool computed = false;
  int n_states = 0;
  double growth_exponent = std::numeric_limits<double>::quiet_NaN();  ///< ln σ_max(Φ(T,0))/T
  double mean_trace = std::numeric_limits<double>::quiet_NaN();       ///< (1/T)∫ tr J dt
  double log_det = std::numeric_limits<double>::quiet_NaN();          ///< ln |det Φ(T, 0)|
  double max_window_growth = std::numeric_limits<double>::quiet_NaN();  ///< max_j σ_max(Φ_j)
  double max_window_t_s = std::numeric_limits<double>::quiet_NaN();     ///< its start
  bool certified = false;  ///< rate_bound < 0
  double rate_bound = std::numeric_limits<double>::quiet_NaN();      ///< r (1/s)
  double bound_constant = std::numeric_limits<double>::quiet_NaN();  ///< c ≥ 1
  double metric_constant = std::numeric_limits<double>::quiet_NaN();  ///< c_P = √(max λmax/min λmin)
  int metrics = 0;  ///< frozen metrics used (redesigns)
  double t_end_s = 0.0;
};

class LtvAnalyzer {
 public:
  /// @param n states of the variational system (≤ kMaxLtvStates); @param dt_s the step;
  /// @param max_steps steps the run may take (reserves the per-step record, at most
  /// kMaxReservedRecords entries).
  LtvAnalyzer(int n, double dt_s, int max_steps, const LtvOptions& options);

  /// A new frozen-time metric from the Jacobian J of the loop in force from the next step on
  /// (call before that step's Step). The first call must come before the first Step.
  void SetMetric(const LtvMatrix& J);
  /// One step: M = Φ(t_{k+1}, t_k) and ∫_{t_k}^{t_{k+1}} tr J dt.
  void Step(const LtvMatrix& M, double trace_integral);
  /// The summary after the steps taken (call once).
  LtvSummary Finish();

  /// Φ(t_k, 0) = phi()·e^{log_scale()} after k steps.
  const LtvMatrix& phi() const { return phi_; }
  double log_scale() const { return phi_log_; }
  /// The windows completed, in order of start.
  const std::vector<LtvWindow>& windows() const { return done_; }
  /// The contraction factor's logarithm ln ρ_k of every step finished (ρ_k in the metrics).
  const std::vector<double>& log_contraction() const { return log_rho_; }
  /// The metric constant so far, see LtvSummary::metric_constant.
  double metric_constant() const;

 private:
  struct Active {
    int start = 0;  // step index
    LtvMatrix phi;
    double log = 0.0;
  };
  void Boundary(int k);     // at step index k (time k·dt): apply the block to the windows
  void Contract(const LtvMatrix& M_prev);  // ln ρ of the pending step with the current metric
  static void Renormalize(LtvMatrix* m, double* log);

  int n_;
  double dt_;
  LtvOptions o_;
  int window_steps_ = 0;
  int stride_steps_ = 0;
  int k_ = 0;  // steps taken
  LtvMatrix phi_;
  double phi_log_ = 0.0;
  double trace_ = 0.0;
  double log_det_ = 0.0;
  LtvMatrix block_;
  double block_log_ = 0.0;
  int next_start_ = 0;
  std::vector<Active> active_;  // ring of capacity window/stride + 1
  int active_head_ = 0, active_count_ = 0;
  std::vector<LtvWindow> done_;
  // Metric: P = L Lᵀ (normalized λmin(P) = 1); L⁻ᵀ; pending step.
  bool have_metric_ = false;
  LtvMatrix L_, Linv_t_;
  LtvMatrix pending_M_, pending_Linv_t_;
  bool pending_ = false;
  double max_lambda_max_ = 0.0;
  int metrics_ = 0;
  std::vector<double> log_rho_;
  LtvMatrix work_, work2_;
};

/// The solution P of (A − σI)ᵀP + P(A − σI) = −I for a matrix with Re λ(A) < σ everywhere
/// (real Schur form by the Riccati solver's kernel, Bartels–Stewart over its 1×1 and 2×2
/// blocks); false when the shifted matrix is not Hurwitz.
bool SolveShiftedLyapunov(const LtvMatrix& A, double sigma, LtvMatrix* P);

/// An upper bound of the largest eigenvalue of the symmetric part of S (n ≤ kMaxLtvStates),
/// tight to 1e-14 relative: Householder tridiagonalization, then bisection on Sturm counts
/// keeping the upper end. The bound is of the tridiagonal matrix's λ_max, which equals S's up
/// to the reduction's backward error (a few ε·‖S‖; callers allow 1e-12 relative). NaN for
/// non-finite entries; −∞ for n = 0. No allocation.
double SymmetricLambdaMax(const LtvMatrix& S);

}  // namespace icestab
