// SPDX-License-Identifier: GPL-3.0-or-later
#include "icestab/sim/ltv.hpp"

#include <algorithm>
#include <cmath>
#include <complex>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>

namespace icestab {
namespace {

using CMatrix = Eigen::Matrix<std::complex<double>, Eigen::Dynamic, Eigen::Dynamic, 0,
                              kMaxLtvStates, kMaxLtvStates>;

// λ_max of a symmetric matrix (eigenvalues only).
double LambdaMax(const LtvMatrix& S) {
  Eigen::SelfAdjointEigenSolver<LtvMatrix> es(S, Eigen::EigenvaluesOnly);
  return es.eigenvalues()[S.rows() - 1];
}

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

// P of (A − σI)ᵀP + P(A − σI) = −I from the complex Schur form A = U T Uᴴ: the shift keeps U,
// and Uᴴ I U = I, so Tσᴴ X + X Tσ = −I with Tσ = T − σI, column by column:
// (Tσᴴ + tσ_jj I) x_j = −e_j − Σ_{k<j} t_kj x_k, Tσᴴ lower triangular. False unless every
// Re t_ii < σ.
bool LyapunovFromSchur(const CMatrix& T, const CMatrix& U, double sigma, CMatrix* X,
                       LtvMatrix* P) {
  const int n = static_cast<int>(T.rows());
  for (int i = 0; i < n; ++i) {
    if (!(T(i, i).real() - sigma < 0.0)) return false;
  }
  for (int j = 0; j < n; ++j) {
    const std::complex<double> tjj = T(j, j) - sigma;
    for (int i = 0; i < n; ++i) {
      std::complex<double> rhs = i == j ? -1.0 : 0.0;
      for (int k = 0; k < j; ++k) rhs -= T(k, j) * (*X)(i, k);
      for (int m = 0; m < i; ++m) rhs -= std::conj(T(m, i)) * (*X)(m, j);
      (*X)(i, j) = rhs / (std::conj(T(i, i) - sigma) + tjj);
    }
  }
  const CMatrix UX = U.lazyProduct(*X);
  *P = UX.lazyProduct(U.adjoint()).real();
  *P = 0.5 * (*P + P->transpose()).eval();
  return P->allFinite();
}

}  // namespace

bool SolveShiftedLyapunov(const LtvMatrix& A, double sigma, LtvMatrix* P) {
  Eigen::ComplexSchur<LtvMatrix> schur(A);
  if (schur.info() != Eigen::Success) return false;
  CMatrix X(A.rows(), A.cols());
  return LyapunovFromSchur(schur.matrixT(), schur.matrixU(), sigma, &X, P);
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
  done_.reserve(static_cast<std::size_t>(max_steps / stride_steps_ + 2));
  log_rho_.reserve(static_cast<std::size_t>(max_steps) + 1);
  L_ = Linv_t_ = pending_M_ = work_ = work2_ = LtvMatrix::Identity(n, n);
  power_v_ = LtvVector::Ones(n);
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

// An upper bound of λ_max(H), H symmetric positive semidefinite: the Rayleigh quotient θ of a
// few power iterations from *v (the previous step's vector), raised by 1e-10 relative, is
// proven an upper bound when the Cholesky factorization of μI − H succeeds (it is then positive
// definite, up to the factorization's backward error, which the 1e-12 allowance below covers).
// When the iteration has not converged that far (clustered singular values), μ = θ(1 + 1e-7)
// is tried (ln ρ then errs by at most 5e-8 per step, on the safe side); otherwise the
// eigenvalue itself.
static double LambdaMaxBound(const LtvMatrix& H, LtvVector* v) {
  double theta = 0.0;
  for (int it = 0; it < 6; ++it) {
    const LtvVector w = H.lazyProduct(*v);
    const double norm = w.norm();
    if (!(norm > 0.0)) break;
    theta = v->dot(w) / v->squaredNorm();
    *v = w / norm;
  }
  if (theta > 0.0) {
    for (double raise : {1e-10, 1e-7}) {
      const double mu = theta * (1.0 + raise);
      LtvMatrix S = -H;
      S.diagonal().array() += mu;
      Eigen::LLT<LtvMatrix> llt(S);
      if (llt.info() == Eigen::Success) return mu;
    }
  }
  v->setOnes();  // restart the next step's iteration from a generic vector
  return LambdaMax(H);
}

void LtvAnalyzer::SetMetric(const LtvMatrix& J) {
  Eigen::ComplexSchur<LtvMatrix> schur(J);
  bool ok = schur.info() == Eigen::Success;
  double abscissa = -std::numeric_limits<double>::infinity();
  for (int i = 0; ok && i < n_; ++i) abscissa = std::max(abscissa, schur.matrixT()(i, i).real());
  ok = ok && std::isfinite(abscissa);
  LtvMatrix P;
  if (ok) {
    const double sigma =
        abscissa < 0.0 ? o_.lyapunov_shift * abscissa : abscissa + o_.unstable_floor;
    CMatrix X(n_, n_);
    ok = LyapunovFromSchur(schur.matrixT(), schur.matrixU(), sigma, &X, &P);
  }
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

void LtvAnalyzer::Contract(const LtvMatrix& M_prev) {
  // ρ = σ_max(L_{k+1}ᵀ M_k L_k⁻ᵀ): ‖z_{k+1}‖_{P_{k+1}} ≤ ρ ‖z_k‖_{P_k}.
  work_ = M_prev.lazyProduct(pending_Linv_t_);
  work2_ = L_.transpose().lazyProduct(work_);
  work_ = work2_.transpose().lazyProduct(work2_);
  const double rho2 = std::max(LambdaMaxBound(work_, &power_v_), 0.0);
  // A relative allowance for the rounding of the products and the eigenvalue.
  log_rho_.push_back(0.5 * std::log(rho2 * (1.0 + 1e-12)));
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
    done_.push_back(LtvWindow{a.start * dt_, 0.5 * std::log(LambdaMax(work_)) + a.log});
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
  s.growth_exponent = (0.5 * std::log(LambdaMax(work_)) + phi_log_) / T;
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
