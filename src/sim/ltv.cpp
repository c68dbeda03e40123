// SPDX-License-Identifier: GPL-3.0-or-later
#include "icestab/sim/ltv.hpp"

#include <algorithm>
#include <cmath>
#include <complex>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>

#include "icestab/control/dense_kernels.hpp"
#include "icestab/sim/record_limits.hpp"

namespace icestab {
namespace {

static_assert(kMaxLtvStates <= kMaxLyapunovOrder, "the metric uses the Lyapunov kernels");

}  // namespace

std::string LtvOptions::Validate() const {
  if (!(window_s > 0.0) || !std::isfinite(window_s)) return "ltv_window_s must be > 0";
  if (!(window_stride_s > 0.0) || !std::isfinite(window_stride_s)) {
    return "ltv_window_stride_s must be > 0";
  }
  if (!(lyapunov_shift >= 0.0 && lyapunov_shift < 1.0)) return "lyapunov_shift must be in [0, 1)";
  if (!(unstable_floor > 0.0) || !std::isfinite(unstable_floor)) {
    return "unstable_floor must be > 0";
  }
  return {};
}

namespace {

// P of (A − σI)ᵀP + P(A − σI) = −I from the real Schur form A = Z T Zᵀ (the project's kernels,
// docs/riccati.md): the shift keeps Z, and Zᵀ(−I)Z = −I, so (T − σI)ᵀY + Y(T − σI) = −I,
// solved by Bartels–Stewart back substitution over T's 1×1 and 2×2 blocks, and P = Z Y Zᵀ.
// `abscissa` receives max Re λ(A). False when the Schur iteration fails or (σ given) when a
// shifted eigenvalue is not in the open left half-plane; `sigma_of` maps the abscissa to σ.
template <typename SigmaOf>
bool ShiftedLyapunovImpl(const LtvMatrix& A, SigmaOf sigma_of, double* abscissa, LtvMatrix* P) {
  const int n = static_cast<int>(A.rows());
  LyapunovMatrix T = A, Z;
  if (!A.allFinite() || !RealSchurInPlace(T, Z, /*want_z=*/true)) return false;
  Eigen::Matrix<std::complex<double>, Eigen::Dynamic, 1, 0, kMaxLtvStates, 1> lambda(n);
  QuasiTriangularEigenvalues(T, lambda);
  double a = -std::numeric_limits<double>::infinity();
  for (int i = 0; i < n; ++i) a = std::max(a, lambda[i].real());
  *abscissa = a;
  if (!std::isfinite(a)) return false;
  const double sigma = sigma_of(a);
  if (!(a - sigma < 0.0)) return false;
  T.diagonal().array() -= sigma;
  LyapunovMatrix Y = -LyapunovMatrix::Identity(n, n);
  SolveQuasiTriangularLyapunov(T, Y);
  const LyapunovMatrix ZY = Z.lazyProduct(Y);
  *P = ZY.lazyProduct(Z.transpose());
  *P = 0.5 * (*P + P->transpose()).eval();
  return P->allFinite();
}

}  // namespace

bool SolveShiftedLyapunov(const LtvMatrix& A, double sigma, LtvMatrix* P) {
  double abscissa = 0.0;
  return ShiftedLyapunovImpl(A, [sigma](double) { return sigma; }, &abscissa, P);
}

LtvAnalyzer::LtvAnalyzer(int n, double dt_s, int max_steps, const LtvOptions& options)
    : n_(n), dt_(dt_s), o_(options) {
  window_steps_ = std::max(1, static_cast<int>(std::lround(o_.window_s / dt_)));
  stride_steps_ = std::max(1, static_cast<int>(std::lround(o_.window_stride_s / dt_)));
  phi_ = LtvMatrix::Identity(n, n);
  block_ = LtvMatrix::Identity(n, n);
  const int capacity = window_steps_ / stride_steps_ + 2;
  active_.resize(static_cast<std::size_t>(capacity));
  for (Active& a : active_) a.phi = LtvMatrix::Identity(n, n);
  // Capped (issue 18): a run of 10^6 s would reserve 400 MB of ln ρ before its first step;
  // beyond the cap the records grow as the run goes.
  done_.reserve(ReservedRecords(static_cast<std::size_t>(max_steps / stride_steps_ + 2)));
  log_rho_.reserve(ReservedRecords(static_cast<std::size_t>(max_steps) + 1));
  L_ = Linv_t_ = pending_M_ = work_ = work2_ = LtvMatrix::Identity(n, n);
  pending_Linv_t_ = LtvMatrix::Identity(n, n);
  // The window starting at step 0.
  active_[0].start = 0;
  active_count_ = 1;
  next_start_ = stride_steps_;
}

void LtvAnalyzer::Renormalize(LtvMatrix* m, double* log) {
  const double norm = m->cwiseAbs().maxCoeff();
  if (norm > 1e100 || (norm < 1e-100 && norm > 0.0)) {
    *m /= norm;
    *log += std::log(norm);
  }
}

double SymmetricLambdaMax(const LtvMatrix& S) {
  const int n = static_cast<int>(S.rows());
  if (n == 0) return -std::numeric_limits<double>::infinity();
  if (!S.allFinite()) return std::numeric_limits<double>::quiet_NaN();
  // Householder tridiagonalization T = Qᵀ S Q on a local copy (scalar loops: at n ≤ 11 they
  // beat Eigen's blocked expressions), the lower triangle kept up to date.
  double a[kMaxLtvStates][kMaxLtvStates];
  for (int j = 0; j < n; ++j) {
    for (int i = 0; i < n; ++i) a[i][j] = 0.5 * (S(i, j) + S(j, i));
  }
  double v[kMaxLtvStates], p[kMaxLtvStates];
  for (int k = 0; k + 2 < n; ++k) {
    double scale = 0.0;
    for (int i = k + 1; i < n; ++i) scale = std::max(scale, std::abs(a[i][k]));
    if (scale == 0.0) continue;
    double norm2 = 0.0;
    for (int i = k + 1; i < n; ++i) {
      v[i] = a[i][k] / scale;
      norm2 += v[i] * v[i];
    }
    const double alpha = (v[k + 1] > 0.0 ? -1.0 : 1.0) * std::sqrt(norm2);
    v[k + 1] -= alpha;  // v = x − αe₁ (scaled), H = I − β v vᵀ
    double vv = 0.0;
    for (int i = k + 1; i < n; ++i) vv += v[i] * v[i];
    a[k + 1][k] = alpha * scale;
    for (int i = k + 2; i < n; ++i) a[i][k] = 0.0;
    if (!(vv > 0.0)) continue;
    const double beta = 2.0 / vv;
    // A22 ← H A22 H = A22 − v wᵀ − w vᵀ with p = β A22 v, w = p − (β/2)(vᵀp) v.
    double vp = 0.0;
    for (int i = k + 1; i < n; ++i) {
      double sum = 0.0;
      for (int j = k + 1; j < n; ++j) sum += a[i][j] * v[j];
      p[i] = beta * sum;
      vp += v[i] * p[i];
    }
    const double K = 0.5 * beta * vp;
    for (int i = k + 1; i < n; ++i) p[i] -= K * v[i];
    for (int i = k + 1; i < n; ++i) {
      for (int j = k + 1; j < n; ++j) a[i][j] -= v[i] * p[j] + p[i] * v[j];
    }
  }
  double d[kMaxLtvStates], e2[kMaxLtvStates];
  double lo = -std::numeric_limits<double>::infinity(), hi = lo;
  for (int i = 0; i < n; ++i) {
    d[i] = a[i][i];
    const double left = i > 0 ? std::abs(a[i][i - 1]) : 0.0;
    const double right = i + 1 < n ? std::abs(a[i + 1][i]) : 0.0;
    e2[i] = right * right;
    lo = std::max(lo, d[i]);  // λ_max ≥ every diagonal entry
    hi = std::max(hi, d[i] + left + right);  // Gershgorin
  }
  if (!std::isfinite(lo) || !std::isfinite(hi)) return std::numeric_limits<double>::quiet_NaN();
  if (lo == hi) return hi;  // diagonal with equal entries, or n = 1
  // Bisection on the Sturm count (the negative pivots of the LDLᵀ of T − xI): the eigenvalues
  // below x. `hi` stays an upper bound of λ_max(T) throughout.
  const double tiny = std::numeric_limits<double>::min();
  for (int it = 0; it < 200; ++it) {
    const double mid = 0.5 * (lo + hi);
    if (!(mid > lo && mid < hi) ||
        hi - lo <= 1e-14 * std::max(std::abs(lo), std::abs(hi))) {
      break;
    }
    int below = 0;
    double q = d[0] - mid;
    for (int i = 0;;) {
      if (q == 0.0) q = -tiny;
      below += q < 0.0;
      if (++i == n) break;
      q = d[i] - mid - e2[i - 1] / q;
    }
    if (below == n) {
      hi = mid;
    } else {
      lo = mid;
    }
  }
  return hi;
}

void LtvAnalyzer::Contract(const LtvMatrix& M_prev) {
  // ρ = σ_max(L_{k+1}ᵀ M_k L_k⁻ᵀ): ‖z_{k+1}‖_{P_{k+1}} ≤ ρ ‖z_k‖_{P_k}. ρ² = λ_max of the
  // product's Gram matrix, from its tridiagonal form (SymmetricLambdaMax: an upper bound of the
  // tridiagonal's λ_max, which is H's up to the reduction's backward error).
  work_ = M_prev.lazyProduct(pending_Linv_t_);
  work2_ = L_.transpose().lazyProduct(work_);
  work_ = work2_.transpose().lazyProduct(work2_);
  const double rho2 = std::max(SymmetricLambdaMax(work_), 0.0);
  // A relative allowance for the rounding of the products and of the reduction.
  log_rho_.push_back(0.5 * std::log(rho2 * (1.0 + 1e-12)));
}

void LtvAnalyzer::SetMetric(const LtvMatrix& J) {
  LtvMatrix P;
  double abscissa = 0.0;
  bool ok = ShiftedLyapunovImpl(
      J,
      [this](double a) { return a < 0.0 ? o_.lyapunov_shift * a : a + o_.unstable_floor; },
      &abscissa, &P);
  if (ok) {
    Eigen::SelfAdjointEigenSolver<LtvMatrix> pe(P, Eigen::EigenvaluesOnly);
    const double lmin = pe.eigenvalues()[0], lmax = pe.eigenvalues()[n_ - 1];
    ok = lmin > 0.0 && std::isfinite(lmax);
    if (ok) {
      P /= lmin;
      max_lambda_max_ = std::max(max_lambda_max_, lmax / lmin);
    }
  }
  if (!ok) {
    // Keep the metric in force (any positive definite P is sound); the first one: identity.
    if (!have_metric_) {
      L_ = Linv_t_ = LtvMatrix::Identity(n_, n_);
      max_lambda_max_ = std::max(max_lambda_max_, 1.0);
      have_metric_ = true;
    }
    ++metrics_;
    return;
  }
  Eigen::LLT<LtvMatrix> llt(P);
  L_ = llt.matrixL();
  Linv_t_ = LtvMatrix::Identity(n_, n_);
  L_.transpose().triangularView<Eigen::Upper>().solveInPlace(Linv_t_);  // Lᵀ·X = I
  have_metric_ = true;
  ++metrics_;
}

void LtvAnalyzer::Step(const LtvMatrix& M, double trace_integral) {
  if (pending_) Contract(pending_M_);
  pending_M_ = M;
  pending_Linv_t_ = Linv_t_;
  pending_ = true;
  trace_ += trace_integral;
  // ln |det Φ| step by step: the product's determinant under- or overflows for stiff loops.
  log_det_ += std::log(std::abs(M.determinant()));
  work_ = M.lazyProduct(phi_);
  phi_ = work_;
  Renormalize(&phi_, &phi_log_);
  work_ = M.lazyProduct(block_);
  block_ = work_;
  Renormalize(&block_, &block_log_);
  ++k_;
  const bool window_ends =
      active_count_ > 0 && active_[active_head_].start + window_steps_ == k_;
  if (window_ends || k_ == next_start_) Boundary(k_);
}

void LtvAnalyzer::Boundary(int k) {
  const int cap = static_cast<int>(active_.size());
  for (int i = 0; i < active_count_; ++i) {
    Active& a = active_[(active_head_ + i) % cap];
    work_ = block_.lazyProduct(a.phi);
    a.phi = work_;
    a.log += block_log_;
    Renormalize(&a.phi, &a.log);
  }
  block_.setIdentity();
  block_log_ = 0.0;
  while (active_count_ > 0 && active_[active_head_].start + window_steps_ == k) {
    Active& a = active_[active_head_];
    work_.noalias() = a.phi.transpose() * a.phi;
    done_.push_back(LtvWindow{a.start * dt_, 0.5 * std::log(SymmetricLambdaMax(work_)) + a.log});
    active_head_ = (active_head_ + 1) % cap;
    --active_count_;
  }
  if (k == next_start_) {
    Active& a = active_[(active_head_ + active_count_) % cap];
    a.start = k;
    a.phi.setIdentity();
    a.log = 0.0;
    ++active_count_;
    next_start_ += stride_steps_;
  }
}

double LtvAnalyzer::metric_constant() const { return std::sqrt(std::max(max_lambda_max_, 1.0)); }

LtvSummary LtvAnalyzer::Finish() {
  LtvSummary s;
  s.n_states = n_;
  s.metrics = metrics_;
  s.t_end_s = k_ * dt_;
  if (k_ == 0) return s;
  if (pending_) {
    Contract(pending_M_);
    pending_ = false;
  }
  s.computed = true;
  const double T = k_ * dt_;
  work_.noalias() = phi_.transpose() * phi_;
  s.growth_exponent = (0.5 * std::log(SymmetricLambdaMax(work_)) + phi_log_) / T;
  s.mean_trace = trace_ / T;
  s.log_det = log_det_;
  // The worst window; a run shorter than one window: the whole run.
  if (done_.empty()) {
    s.max_window_growth = std::exp(s.growth_exponent * T);
    s.max_window_t_s = 0.0;
  } else {
    const LtvWindow* worst = &done_.front();
    for (const LtvWindow& w : done_) {
      if (w.log_growth > worst->log_growth) worst = &w;
    }
    s.max_window_growth = std::exp(worst->log_growth);
    s.max_window_t_s = worst->t_s;
  }
  // r: the worst windowed mean of ln ρ_k per second (windows as above; the whole run when it is
  // shorter than one); c_ρ: the exact max over every s ≤ t of Σ_{s ≤ k < t} (ln ρ_k − r·dt).
  const int n_steps = static_cast<int>(log_rho_.size());
  double r = -std::numeric_limits<double>::infinity();
  if (n_steps < window_steps_) {
    double sum = 0.0;
    for (double v : log_rho_) sum += v;
    r = sum / (n_steps * dt_);
  } else {
    double sum = 0.0;
    for (int k = 0; k < window_steps_; ++k) sum += log_rho_[k];
    for (int start = 0;; start += stride_steps_) {
      r = std::max(r, sum / (window_steps_ * dt_));
      const int next = start + stride_steps_;
      if (next + window_steps_ > n_steps) break;
      for (int k = start; k < next; ++k) sum -= log_rho_[k];
      for (int k = start + window_steps_; k < next + window_steps_; ++k) sum += log_rho_[k];
    }
  }
  double best = 0.0, here = 0.0;
  for (double v : log_rho_) {
    here = std::max(0.0, here + v - r * dt_);
    best = std::max(best, here);
  }
  s.rate_bound = r;
  s.metric_constant = metric_constant();
  s.bound_constant = s.metric_constant * std::exp(best);
  s.certified = r < 0.0 && std::isfinite(s.bound_constant);
  return s;
}

}  // namespace icestab
