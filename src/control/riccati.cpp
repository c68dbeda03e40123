// SPDX-License-Identifier: GPL-3.0-or-later
#include "icestab/control/riccati.hpp"

#include <algorithm>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <limits>
#include <stdexcept>

#include <Eigen/SVD>

namespace icestab {
namespace {

constexpr double kEps = std::numeric_limits<double>::epsilon();
constexpr int kMessageCapacity = 1024;
// Balancing factors are powers of two within [2^-kMaxScaleExponent, 2^kMaxScaleExponent].
constexpr int kMaxScaleExponent = 400;
constexpr int kMaxBalancingSweeps = 60;
// Polish on the caller's data when its residual exceeds the balanced one by this factor.
constexpr double kPolishRatio = 100.0;
// A chord step must lower the residual this much for the next step to be a chord step too.
constexpr double kChordContraction = 1e-2;
// A chord step whose predicted residual (the last contraction times the current residual) is
// below this times residual_tolerance is not checked in Schur coordinates (the balanced
// residual that follows is).
constexpr double kUnverifiedChordFactor = 1e-2;

// Appends printf-formatted text to a fixed buffer (no allocation).
struct MessageBuffer {
  MessageBuffer() { text[0] = '\0'; }  // not zero-filled: a solve builds one per call
  char text[kMessageCapacity];
  int length = 0;
  void Add(const char* format, ...) __attribute__((format(printf, 2, 3))) {
    if (length >= kMessageCapacity - 1) return;
    va_list args;
    va_start(args, format);
    const int written = std::vsnprintf(text + length, kMessageCapacity - length, format, args);
    va_end(args);
    if (written > 0) length = std::min(length + written, kMessageCapacity - 1);
  }
};

template <typename M>
void Symmetrize(M& X) {
  const Eigen::Index n = X.rows();
  for (Eigen::Index j = 0; j < n; ++j) {
    for (Eigen::Index i = j + 1; i < n; ++i) {
      const double s = 0.5 * (X(i, j) + X(j, i));
      X(i, j) = s;
      X(j, i) = s;
    }
  }
}

// dst ← X (resized); false if X has an infinite or NaN entry (x − x is 0 exactly for finite x).
template <typename Dst>
bool CopyFinite(const Eigen::Ref<const Eigen::MatrixXd>& X, Dst& dst) {
  const Eigen::Index rows = X.rows(), cols = X.cols();
  dst.resize(rows, cols);
  double acc = 0.0;
  for (Eigen::Index j = 0; j < cols; ++j) {
    for (Eigen::Index i = 0; i < rows; ++i) {
      const double v = X(i, j);
      dst(i, j) = v;
      acc += v - v;
    }
  }
  return acc == 0.0;
}

template <typename M>
double MaxAsymmetry(const M& X) {
  double a = 0.0;
  for (Eigen::Index j = 0; j < X.cols(); ++j)
    for (Eigen::Index i = j + 1; i < X.rows(); ++i) a = std::max(a, std::abs(X(i, j) - X(j, i)));
  return a;
}

// Largest real part over the diagonal blocks of a quasi-triangular T.
template <typename M>
double MaxRealPart(const M& T) {
  const int N = static_cast<int>(T.rows());
  double worst = -std::numeric_limits<double>::infinity();
  for (int i = 0; i < N;) {
    if (i + 1 < N && T(i + 1, i) != 0.0) {
      worst = std::max(worst, 0.5 * (T(i, i) + T(i + 1, i + 1)));
      i += 2;
    } else {
      worst = std::max(worst, T(i, i));
      i += 1;
    }
  }
  return worst;
}

// C = op(A)·op(B) (op = transpose when TA/TB) for n×n bounded matrices. At n = 7, the servo
// loop's order, through fixed-size maps: Eigen then unrolls the coefficient-based product
// (measured 60–65 ns against 90–105 ns for the run-time-size lazyProduct). kMinus: C −= ….
enum class Accumulate { kAssign, kMinus };
template <bool Transposed, typename M>
decltype(auto) Op(const M& X) {
  if constexpr (Transposed)
    return X.transpose();
  else
    return (X);
}
template <Accumulate Acc, typename L, typename R, typename D>
void Assign(const L& lhs, const R& rhs, D& dst) {
  if constexpr (Acc == Accumulate::kAssign)
    dst.noalias() = lhs.lazyProduct(rhs);
  else
    dst.noalias() -= lhs.lazyProduct(rhs);
}
// C = op(A)·op(B) through fixed-size maps when op(A) is R×K and op(B) K×Cols; false (and
// nothing done) otherwise.
template <int R, int K, int Cols, bool TA, bool TB, Accumulate Acc, typename MA, typename MB,
          typename MC>
bool FixedProduct(const MA& A, const MB& B, MC& C) {
  const Eigen::Index r = TA ? A.cols() : A.rows(), k = TA ? A.rows() : A.cols();
  const Eigen::Index c = TB ? B.rows() : B.cols();
  if (r != R || k != K || c != Cols) return false;
  using FA = Eigen::Matrix<double, TA ? K : R, TA ? R : K>;
  using FB = Eigen::Matrix<double, TB ? Cols : K, TB ? K : Cols>;
  using FC = Eigen::Matrix<double, R, Cols>;
  using Stride = Eigen::OuterStride<>;
  const Eigen::Map<const FA, 0, Stride> a(A.data(), Stride(A.outerStride()));
  const Eigen::Map<const FB, 0, Stride> b(B.data(), Stride(B.outerStride()));
  if constexpr (Acc == Accumulate::kAssign) C.resize(R, Cols);
  Eigen::Map<FC, 0, Stride> cm(C.data(), Stride(C.outerStride()));
  Assign<Acc>(Op<TA>(a), Op<TB>(b), cm);
  return true;
}

// C = op(A)·op(B) for the thin products of the solver (n×n by n×m, n×m by m×n, m×n by n×n):
// fixed-size maps for the servo loop's n = 7, m = 2 (the run-time-size lazyProduct cost
// 250–300 cycles each there, measured), run-time-size lazy products otherwise.
template <bool TA, bool TB, Accumulate Acc = Accumulate::kAssign, typename MA, typename MB,
          typename MC>
void ThinProduct(const MA& A, const MB& B, MC& C) {
  if (FixedProduct<7, 7, 2, TA, TB, Acc>(A, B, C)) return;
  if (FixedProduct<7, 2, 7, TA, TB, Acc>(A, B, C)) return;
  if (FixedProduct<2, 7, 7, TA, TB, Acc>(A, B, C)) return;
  Assign<Acc>(Op<TA>(A), Op<TB>(B), C);
}

template <bool TA, bool TB, Accumulate Acc = Accumulate::kAssign, typename MA, typename MB,
          typename MC>
void SquareProduct(const MA& A, const MB& B, MC& C) {
  if (A.rows() == 7) {
    using F7 = Eigen::Matrix<double, 7, 7>;
    using Stride = Eigen::OuterStride<>;
    const Eigen::Map<const F7, 0, Stride> a(A.data(), Stride(A.outerStride()));
    const Eigen::Map<const F7, 0, Stride> b(B.data(), Stride(B.outerStride()));
    if constexpr (Acc == Accumulate::kAssign) C.resize(7, 7);
    Eigen::Map<F7, 0, Stride> c(C.data(), Stride(C.outerStride()));
    Assign<Acc>(Op<TA>(a), Op<TB>(b), c);
    return;
  }
  Assign<Acc>(Op<TA>(A), Op<TB>(B), C);
}

}  // namespace

std::string CareOptions::Validate() const {
  MessageBuffer m;
  auto positive = [&m](const char* name, double v) {
    if (!(v > 0.0) || !std::isfinite(v)) m.Add("%s = %g must be positive and finite; ", name, v);
  };
  positive("symmetry_tolerance", symmetry_tolerance);
  positive("axis_tolerance", axis_tolerance);
  positive("residual_tolerance", residual_tolerance);
  positive("acceptable_residual", acceptable_residual);
  if (!(max_condition_estimate > 0.0))  // +∞ allowed (the default)
    m.Add("max_condition_estimate = %g must be positive; ", max_condition_estimate);
  positive("max_u11_condition", max_u11_condition);
  positive("pbh_tolerance", pbh_tolerance);
  if (max_refinement_iterations < 0)
    m.Add("max_refinement_iterations = %d must be ≥ 0; ", max_refinement_iterations);
  if (!(schur_reuse_tolerance >= 0.0) || !(schur_reuse_tolerance <= 1e-12))
    m.Add("schur_reuse_tolerance = %g must lie in [0, 1e-12]; ", schur_reuse_tolerance);
  if (!(chord_residual >= 0.0) || !(chord_residual <= 1e-2))
    m.Add("chord_residual = %g must lie in [0, 1e-2]; ", chord_residual);
  if (max_newton_iterations < 1)
    m.Add("max_newton_iterations = %d must be ≥ 1; ", max_newton_iterations);
  if (residual_tolerance > acceptable_residual)
    m.Add("residual_tolerance = %g must not exceed acceptable_residual = %g; ",
          residual_tolerance, acceptable_residual);
  std::string out(m.text, static_cast<std::size_t>(m.length));
  if (out.size() >= 2) out.resize(out.size() - 2);  // drop the trailing "; "
  return out;
}

std::string_view ToString(CareStatus s) {
  switch (s) {
    case CareStatus::kNotRun: return "not_run";
    case CareStatus::kOk: return "ok";
    case CareStatus::kNotStabilizable: return "not_stabilizable";
    case CareStatus::kNotDetectable: return "not_detectable";
    case CareStatus::kHamiltonianEigenvalueOnAxis: return "hamiltonian_eigenvalue_on_axis";
    case CareStatus::kIllConditioned: return "ill_conditioned";
    case CareStatus::kNotConverged: return "not_converged";
    case CareStatus::kBadInput: return "bad_input";
  }
  return "unknown";
}

std::string_view ToString(CarePath p) {
  switch (p) {
    case CarePath::kNone: return "none";
    case CarePath::kCold: return "cold";
    case CarePath::kWarm: return "warm";
  }
  return "unknown";
}

CareSolver::CareSolver(const CareOptions& options)
    : options_(options),
      u11_lu_(kMaxCareStates),
      diagnosis_eigen_(kMaxCareStates) {
  const std::string problems = options_.Validate();
  if (!problems.empty()) throw std::invalid_argument("CareOptions: " + problems);
  result_.message.reserve(kMessageCapacity);
}

void CareSolver::ResetResult() {
  result_.status = CareStatus::kNotRun;
  result_.message.assign("not run");
  result_.path = CarePath::kNone;
  result_.warm_start_rejected = false;
  result_.P.resize(0, 0);
  result_.K.resize(0, 0);
  result_.closed_loop_eigenvalues.resize(0);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  result_.relative_residual = nan;
  result_.balanced_residual = nan;
  result_.condition_estimate = nan;
  result_.u11_condition = nan;
  result_.newton_iterations = 0;
  result_.chord_iterations = 0;
  result_.final_schur_reused = false;
  tc_valid_ = false;
  chord_basis_ = false;
  basis_orthogonal_ = true;
  pieces_of_ps_ = false;
}

void CareSolver::Fail(CareStatus status, const char* format, ...) {
  char text[kMessageCapacity];
  va_list args;
  va_start(args, format);
  std::vsnprintf(text, sizeof text, format, args);
  va_end(args);
  result_.status = status;
  result_.message.assign(text);
}

bool CareSolver::Prepare(const Eigen::Ref<const Eigen::MatrixXd>& A,
                         const Eigen::Ref<const Eigen::MatrixXd>& B,
                         const Eigen::Ref<const Eigen::MatrixXd>& Q,
                         const Eigen::Ref<const Eigen::MatrixXd>& R,
                         const Eigen::Ref<const Eigen::MatrixXd>* K0) {
  ResetResult();
  MessageBuffer m;
  const int n = static_cast<int>(A.rows());
  const int m_in = static_cast<int>(B.cols());
  if (A.rows() != A.cols() || n < 1 || n > kMaxCareStates)
    m.Add("A is %d×%d, it must be square with 1 ≤ n ≤ %d; ", n, static_cast<int>(A.cols()),
          kMaxCareStates);
  if (B.rows() != A.rows() || m_in < 1 || m_in > kMaxCareInputs)
    m.Add("B is %d×%d, it must be n×m with n = %d and 1 ≤ m ≤ %d; ",
          static_cast<int>(B.rows()), m_in, n, kMaxCareInputs);
  if (Q.rows() != A.rows() || Q.cols() != A.rows())
    m.Add("Q is %d×%d, it must be n×n with n = %d; ", static_cast<int>(Q.rows()),
          static_cast<int>(Q.cols()), n);
  if (R.rows() != B.cols() || R.cols() != B.cols())
    m.Add("R is %d×%d, it must be m×m with m = %d; ", static_cast<int>(R.rows()),
          static_cast<int>(R.cols()), m_in);
  if (K0 != nullptr && (K0->rows() != B.cols() || K0->cols() != A.rows()))
    m.Add("K0 is %d×%d, it must be m×n = %d×%d; ", static_cast<int>(K0->rows()),
          static_cast<int>(K0->cols()), m_in, n);
  // The shapes fit the bounded members: copy, checking finiteness on the way (one pass per
  // matrix; Eigen's allFinite and the copies were more than half of a warm solve's input
  // handling, measured).
  if (m.length == 0) {
    if (!CopyFinite(A, A_)) m.Add("A has a non-finite entry; ");
    if (!CopyFinite(B, B_)) m.Add("B has a non-finite entry; ");
    if (!CopyFinite(Q, Q_)) m.Add("Q has a non-finite entry; ");
    if (!CopyFinite(R, R_)) m.Add("R has a non-finite entry; ");
    if (K0 != nullptr && !CopyFinite(*K0, K0_)) m.Add("K0 has a non-finite entry; ");
  }
  if (m.length == 0) {
    const double qmax = Q_.cwiseAbs().maxCoeff();
    const double qasym = MaxAsymmetry(Q_);
    if (qasym > options_.symmetry_tolerance * qmax)
      m.Add("Q is not symmetric (max|Q − Q'| = %.3g, max|Q| = %.3g); ", qasym, qmax);
    const double rmax = R_.cwiseAbs().maxCoeff();
    const double rasym = MaxAsymmetry(R_);
    if (rasym > options_.symmetry_tolerance * rmax)
      m.Add("R is not symmetric (max|R − R'| = %.3g, max|R| = %.3g); ", rasym, rmax);
  }
  if (m.length > 0) {
    if (m.length >= 2) m.text[m.length - 2] = '\0';
    Fail(CareStatus::kBadInput, "%s", m.text);
    return false;
  }

  n_ = n;
  m_ = m_in;
  Symmetrize(Q_);
  Symmetrize(R_);
  llt_.compute(R_);
  const double rmax = R_.cwiseAbs().maxCoeff();
  if (llt_.info() != Eigen::Success) {
    Fail(CareStatus::kBadInput, "R is not positive definite (Cholesky factorisation failed)");
    return false;
  }
  const double lmin = llt_.matrixLLT().diagonal().minCoeff();
  if (lmin * lmin <= 10.0 * kEps * rmax) {
    Fail(CareStatus::kBadInput,
         "R is not positive definite to working precision (smallest Cholesky pivot² %.3g ≤ "
         "10·eps·max|R| = %.3g)",
         lmin * lmin, 10.0 * kEps * rmax);
    return false;
  }
  // W = B·L⁻ᵀ, so that G = B·R⁻¹·B' = W·W'.
  // Column by column (W·L' = B, L lower triangular, m ≤ 4): Eigen's general triangular solve
  // costs more than the rest of Prepare at these sizes.
  const auto& L = llt_.matrixLLT();
  W_.resize(n, m_in);
  for (int j = 0; j < m_in; ++j) {
    for (int i = 0; i < n; ++i) {
      double v = B_(i, j);
      for (int k = 0; k < j; ++k) v -= W_(i, k) * L(j, k);
      W_(i, j) = v / L(j, j);
    }
  }
  return true;
}

void CareSolver::ComputeScaling() {
  qs_norm_valid_ = false;
  const int n = n_;
  ThinProduct<false, true>(W_, W_, Gs_);
  As_ = A_;
  Qs_ = Q_;
  Ws_ = W_;
  d_.setOnes(n);
  sigma_ = 1.0;
  if (!options_.balance) return;

  // σ = 4^k ≈ ‖Q‖/‖G‖ makes the two off-diagonal blocks of H equally large (√σ exact).
  const double qn = Qs_.norm(), gn = Gs_.norm();
  if (qn > 0.0 && gn > 0.0) {
    const int k = static_cast<int>(std::lround(0.25 * std::log2(qn / gn)));
    const int kc = std::clamp(k, -kMaxScaleExponent / 2, kMaxScaleExponent / 2);
    sigma_ = std::ldexp(1.0, 2 * kc);
    Gs_ *= sigma_;
    Qs_ /= sigma_;
    Ws_ *= std::ldexp(1.0, kc);
  }

  // Symplectic balancing (dgebal's scaling loop restricted to diag(D⁻¹, D)): raising d_i by f
  // multiplies column i of H and row n+i by f and divides row i and column n+i by f, i.e.
  // scales column i of A and of Q by f, row i of A and of G by 1/f.
  const double lo = std::ldexp(1.0, -kMaxScaleExponent), hi = std::ldexp(1.0, kMaxScaleExponent);
  for (int sweep = 0; sweep < kMaxBalancingSweeps; ++sweep) {
    bool changed = false;
    for (int i = 0; i < n; ++i) {
      double c = std::sqrt(As_.col(i).squaredNorm() - As_(i, i) * As_(i, i) +
                           Qs_.col(i).squaredNorm());
      double r = std::sqrt(As_.row(i).squaredNorm() - As_(i, i) * As_(i, i) +
                           Gs_.row(i).squaredNorm());
      if (!(c > 0.0) || !(r > 0.0)) continue;
      const double s = c + r;
      double f = 1.0;
      double g = r / 2.0;
      while (c < g && d_[i] * f < hi) {
        f *= 2.0;
        c *= 2.0;
        r /= 2.0;
        g /= 2.0;
      }
      g = c / 2.0;
      while (g >= r && d_[i] * f > lo) {
        f /= 2.0;
        c /= 2.0;
        g /= 2.0;
        r *= 2.0;
      }
      if (c + r >= 0.95 * s) continue;
      d_[i] *= f;
      As_.col(i) *= f;
      As_.row(i) /= f;
      Qs_.col(i) *= f;
      Qs_.row(i) *= f;
      Gs_.col(i) /= f;
      Gs_.row(i) /= f;
      Ws_.row(i) /= f;
      changed = true;
    }
    if (!changed) break;
  }
}

void CareSolver::ApplyPreviousScaling() {
  qs_norm_valid_ = false;
  // The previous solve's σ and D, applied as they are (exact: powers of two):
  // As = D⁻¹AD, Gs = σ·D⁻¹GD⁻¹, Qs = DQD/σ, Ws = √σ·D⁻¹W.
  const int n = n_;
  ThinProduct<false, true>(W_, W_, Gs_);
  As_ = A_;
  Qs_ = Q_;
  Ws_ = W_;
  // σ and the dᵢ are powers of two: products with their reciprocals are exact, the same
  // values as the quotients (which cost a division per entry).
  const double root_sigma = std::sqrt(sigma_), inv_sigma = 1.0 / sigma_;
  double inv_d[kMaxCareStates];
  for (int i = 0; i < n; ++i) inv_d[i] = 1.0 / d_[i];
  for (int j = 0; j < n; ++j) {
    const double gj = sigma_ * inv_d[j], qj = d_[j] * inv_sigma;
    for (int i = 0; i < n; ++i) {
      As_(i, j) *= d_[j] * inv_d[i];
      Gs_(i, j) *= gj * inv_d[i];
      Qs_(i, j) *= qj * d_[i];
    }
  }
  for (int i = 0; i < n; ++i) Ws_.row(i) *= root_sigma * inv_d[i];
}

double CareSolver::ResidualOf(const CareStateMatrix& A, const CareInputMatrix& W,
                              const CareStateMatrix& Q, double q_norm, const CareStateMatrix& P,
                              CareStateMatrix& residual) {
  // Coefficient-based (lazy) products throughout: at these sizes Eigen's blocked GEMM (chosen
  // once rows + columns + depth ≥ 20, i.e. already at n = 7) spends most of its time packing.
  SquareProduct<true, false>(A, P, work1_);
  ThinProduct<false, false>(P, W, work_nm_);
  ThinProduct<false, true>(work_nm_, work_nm_, work2_);
  residual = work1_ + work1_.transpose() - work2_ + Q;
  const double den = 2.0 * work1_.norm() + work2_.norm() + q_norm;
  return den > 0.0 ? residual.norm() / den : 0.0;
}

double CareSolver::BalancedResidual(const CareStateMatrix& P, CareStateMatrix& residual) {
  // ‖Qs‖_F once per scaling (the same bytes as evaluating it each time).
  if (!qs_norm_valid_) {
    qs_norm_ = Qs_.norm();
    qs_norm_valid_ = true;
  }
  return ResidualOf(As_, Ws_, Qs_, qs_norm_, P, residual);
}

bool CareSolver::KleinmanInSchurCoordinates(int max_steps, int& steps) {
  // Kleinman's step and the chord steps that follow it, all with the Schur basis of
  // Ac₀ = As − Ws·V = Uc·Tc·Uc', worked in its coordinates: with Â = Uc'·As·Uc, Ŵ = Uc'·Ws,
  // V̂ = V·Uc, Q̂ = Uc'·Qs·Uc and P̂ = Uc'·P·Uc the equation and the Frobenius norms of its
  // residual are those of the balanced problem, and each step is one quasi-triangular
  // Lyapunov solve and one residual — no transformation of right-hand sides and corrections.
  // Â is formed by its two products, not as Tc + Ŵ·V̂: that differs from Uc'·As·Uc by the
  // QR's backward error (~eps·‖Ac‖), and for the paper's nearly uncontrollable integrators
  // (κ ~ 1e17) its solution had balanced residuals of 1e-11 in the real problem (measured).
  // Returns true if the residual, evaluated here, reached residual_tolerance; false also when
  // the last chord step was left to the caller's balanced residual to check. Ps_ is set
  // either way.
  SquareProduct<true, false>(Uc_, Qs_, Y_);
  SquareProduct<false, false>(Y_, Uc_, Qh_);
  ThinProduct<true, false>(Uc_, Ws_, Wh_);
  ThinProduct<false, false>(V_, Uc_, Vh_);
  Ph_ = -Qh_;
  ThinProduct<true, false, Accumulate::kMinus>(Vh_, Vh_, Ph_);
  SolveQuasiTriangularLyapunov(Tc_, Ph_, lyapunov_factors_);
  Symmetrize(Ph_);
  ++steps;
  ++result_.newton_iterations;
  SquareProduct<true, false>(Uc_, As_, Y_);
  SquareProduct<false, false>(Y_, Uc_, Ah_);
  const double qh_norm = Qh_.norm();
  double r = ResidualOf(Ah_, Wh_, Qh_, qh_norm, Ph_, Rh_);
  bool chord = options_.chord_residual > 0.0 && r <= options_.chord_residual;
  double contraction = 1.0;  // of the last chord step
  bool verified = true;      // r is the residual of P̂
  while (chord && r > options_.residual_tolerance && steps < max_steps) {
    // Chord step: Tc'Δ + ΔTc = −R̂(P̂), Tc factoring Â − Ŵ·V̂ (Kleinman's closed loop), not
    // Â − Ĝ·P̂.
    P_new_ = -Rh_;
    SolveQuasiTriangularLyapunovAgain(Tc_, lyapunov_factors_, P_new_);
    Symmetrize(P_new_);
    P_new_ += Ph_;
    // The last step's contraction puts this one a hundredfold below the tolerance: its
    // residual is not evaluated here but in balanced coordinates by the caller, whose check
    // decides (and continues with Newton steps if it fails).
    verified = contraction * r > kUnverifiedChordFactor * options_.residual_tolerance;
    const double r_new =
        verified ? ResidualOf(Ah_, Wh_, Qh_, qh_norm, P_new_, residual_new_) : 0.0;
    if (!(r_new < r)) break;  // discarded: Newton steps from P̂ take over
    ++steps;
    ++result_.newton_iterations;
    ++result_.chord_iterations;
    Ph_.swap(P_new_);
    if (!verified) break;
    contraction = r_new / r;
    chord = contraction <= kChordContraction;
    Rh_.swap(residual_new_);
    r = r_new;
  }
  // Back to balanced coordinates: Ps = Uc·P̂·Uc'.
  SquareProduct<false, false>(Uc_, Ph_, Y_);
  SquareProduct<false, true>(Y_, Uc_, Ps_);
  Symmetrize(Ps_);
  return verified && r <= options_.residual_tolerance;
}

int CareSolver::SchurOfClosedLoop(bool want_vectors) {
  Tc_ = Ac_;
  tc_valid_ = false;
  chord_basis_ = false;
  const std::span<const std::complex<double>> hints =
      options_.shift_hints ? std::span<const std::complex<double>>(hints_.data(), hints_.size())
                           : std::span<const std::complex<double>>();
  if (!RealSchurInPlace(Tc_, Uc_, want_vectors, hints)) return 2;
  tc_valid_ = true;
  chord_basis_ = want_vectors;
  basis_orthogonal_ = true;
  UpdateShiftHints();
  closed_loop_max_real_ = MaxRealPart(Tc_);
  return closed_loop_max_real_ < 0.0 ? 0 : 1;
}

void CareSolver::UpdateShiftHints() {
  hints_.resize(Tc_.rows());
  QuasiTriangularEigenvalues(Tc_, hints_);
}

int CareSolver::FinalSchurOfClosedLoop() {
  // Ac = As − Gs·Ps for the returned P. Tc_ is the Schur form of the last linearisation Ac_:
  // Ac_ + F = Uc·Tc_·Uc' exactly, F the backward error of the QR algorithm (a few eps·‖Ac‖).
  // If ‖Ac − Ac_‖_F ≤ schur_reuse_tolerance·‖Ac‖_F, Tc_ is a Schur form of Ac + F + (Ac_ − Ac),
  // i.e. of A − BK within the same backward error as a fresh QR plus at most that much more,
  // and the eigenvalues and κ are taken from it.
  work1_ = As_;
  SquareProduct<false, false, Accumulate::kMinus>(Gs_, Ps_, work1_);
  if (options_.schur_reuse_tolerance > 0.0 && tc_valid_ && Ac_.rows() == n_) {
    double diff_sq = 0.0, norm_sq = 0.0;
    for (int j = 0; j < n_; ++j) {
      for (int i = 0; i < n_; ++i) {
        const double d = work1_(i, j) - Ac_(i, j);
        diff_sq += d * d;
        norm_sq += work1_(i, j) * work1_(i, j);
      }
    }
    const double tol = options_.schur_reuse_tolerance;
    if (diff_sq <= tol * tol * norm_sq) {
      result_.final_schur_reused = true;
      return closed_loop_max_real_ < 0.0 ? 0 : 1;
    }
  }
  Ac_ = work1_;
  return SchurOfClosedLoop(false);  // eigenvalues and κ need Tc_ only
}

void CareSolver::SolveLyapunovInPlace(LyapunovMatrix& C) {
  // Ac = Uc·Tc·Uc':  Tc'(Uc'XUc) + (Uc'XUc)Tc = Uc'CUc, X = Uc·Y·Uc'; for the Hamiltonian
  // basis Uc = U11 and X = U11⁻ᵀ·Y·U11⁻¹.
  SquareProduct<true, false>(Uc_, C, Y_);
  SquareProduct<false, false>(Y_, Uc_, C);
  SolveQuasiTriangularLyapunov(Tc_, C);
  if (basis_orthogonal_) {
    SquareProduct<false, false>(Uc_, C, Y_);
    SquareProduct<false, true>(Y_, Uc_, C);
  } else {
    SquareProduct<true, false>(Wc_, C, Y_);
    SquareProduct<false, false>(Y_, Wc_, C);
  }
  Symmetrize(C);
}

CareSolver::NewtonOutcome CareSolver::NewtonSteps(int max_steps, bool from_gain) {
  int steps = 0;
  if (from_gain) {
    // Kleinman's first step from the gain: (As − Ws·V)'P + P(As − Ws·V) = −(Qs + V'V).
    Ac_ = As_;
    ThinProduct<false, false, Accumulate::kMinus>(Ws_, V_, Ac_);
    const int s = SchurOfClosedLoop(true);
    if (s != 0) return s == 1 ? NewtonOutcome::kUnstable : NewtonOutcome::kSchurFailed;
    const bool converged = KleinmanInSchurCoordinates(max_steps, steps);
    balanced_residual_ = BalancedResidual(Ps_, residual_);
    pieces_of_ps_ = true;
    // Converged in Schur coordinates: the balanced residual differs from that one by the
    // rounding of the transformation only, and is what the result reports.
    if (converged) return NewtonOutcome::kConverged;
    chord_basis_ = false;  // chord steps with this basis were had or not worth it: Newton next
  } else {
    balanced_residual_ = BalancedResidual(Ps_, residual_);
    pieces_of_ps_ = true;
  }
  // The Hamiltonian basis factors Ac of the Schur solution itself (not of an earlier P):
  // its chord step is a Newton step up to the QR's backward error, whatever the residual.
  bool chord = chord_basis_ && (!basis_orthogonal_ || balanced_residual_ <= options_.chord_residual);
  for (;;) {
    if (balanced_residual_ <= options_.residual_tolerance) return NewtonOutcome::kConverged;
    if (steps >= max_steps) return NewtonOutcome::kMaxIterations;
    // Newton step in correction form: Ac'Δ + ΔAc = −Res(P), Ac = As − Gs·P; a chord step
    // solves it with the basis at hand, which factors Ac of an earlier P (or, for the
    // Hamiltonian basis, of the Schur solution up to the QR's backward error).
    if (!chord) {
      Ac_ = As_;
      SquareProduct<false, false, Accumulate::kMinus>(Gs_, Ps_, Ac_);
      const int s = SchurOfClosedLoop(true);
      if (s != 0) return s == 1 ? NewtonOutcome::kUnstable : NewtonOutcome::kSchurFailed;
    }
    P_new_ = -residual_;
    SolveLyapunovInPlace(P_new_);
    P_new_ += Ps_;
    const double r_new = BalancedResidual(P_new_, residual_new_);
    pieces_of_ps_ = false;
    if (chord) {
      // The chord's convergence is linear; keep chording only while it contracts strongly.
      // A chord step that does not lower the residual is discarded (a full step follows).
      chord = r_new <= kChordContraction * balanced_residual_;
      if (!(r_new < balanced_residual_)) continue;
      ++result_.chord_iterations;
    } else {
      if (!(r_new < balanced_residual_)) return NewtonOutcome::kStagnated;  // rounding floor
      chord = r_new <= options_.chord_residual;
    }
    ++steps;
    pieces_of_ps_ = true;
    Ps_.swap(P_new_);
    residual_.swap(residual_new_);
    balanced_residual_ = r_new;
    ++result_.newton_iterations;
  }
}

void CareSolver::Diagnose(CareStatus fallback, const char* what) {
  // PBH tests on the balanced data (same modes; better-scaled rank decisions).
  using CMat = Eigen::Matrix<std::complex<double>, Eigen::Dynamic, Eigen::Dynamic, 0,
                             2 * kMaxCareStates, 2 * kMaxCareStates>;
  const int n = n_;
  diagnosis_eigen_.compute(As_, false);
  if (diagnosis_eigen_.info() != Eigen::Success) {
    Fail(fallback, "%s", what);
    return;
  }
  const double anorm = As_.norm(), wnorm = Ws_.norm(), qnorm = Qs_.norm();
  const int m = m_;
  const double near = std::sqrt(options_.pbh_tolerance);
  CMat M;
  for (int pass = 0; pass < 2; ++pass) {
    for (int k = 0; k < n; ++k) {
      const std::complex<double> lambda = diagnosis_eigen_.eigenvalues()[k];
      const double scale = anorm + std::abs(lambda);
      if (pass == 0) {
        if (lambda.real() < -near * scale) continue;
        M.setZero(n, n + m);
        M.leftCols(n) = As_.cast<std::complex<double>>();
        M.leftCols(n).diagonal().array() -= lambda;
        M.rightCols(m) = Ws_.cast<std::complex<double>>();
        Eigen::JacobiSVD<CMat> svd(M);
        const double smin = svd.singularValues()[n - 1];
        if (smin <= options_.pbh_tolerance * (scale + wnorm)) {
          Fail(CareStatus::kNotStabilizable,
               "(A, B) is not stabilizable: the mode λ = %.6g%+.6gi of A is uncontrollable "
               "(PBH σ_min[A − λI, BL⁻ᵀ] = %.3g, R = LL'); %s",
               lambda.real(), lambda.imag(), smin, what);
          return;
        }
      } else {
        if (std::abs(lambda.real()) > near * scale) continue;
        M.setZero(2 * n, n);
        M.topRows(n) = As_.cast<std::complex<double>>();
        M.topRows(n).diagonal().array() -= lambda;
        M.bottomRows(n) = Qs_.cast<std::complex<double>>();
        Eigen::JacobiSVD<CMat> svd(M);
        const double smin = svd.singularValues()[n - 1];
        if (smin <= options_.pbh_tolerance * (scale + qnorm)) {
          Fail(CareStatus::kNotDetectable,
               "(Q, A) is not detectable: the mode λ = %.6g%+.6gi of A on the imaginary axis "
               "is unobservable through Q (PBH σ_min[A − λI; Q] = %.3g); %s",
               lambda.real(), lambda.imag(), smin, what);
          return;
        }
      }
    }
  }
  Fail(fallback, "%s", what);
}

void CareSolver::SolveCold() {
  const int n = n_, N = 2 * n_;
  result_.path = CarePath::kCold;
  H_.resize(N, N);
  H_.topLeftCorner(n, n) = As_;
  H_.topRightCorner(n, n) = -Gs_;
  H_.bottomLeftCorner(n, n) = -Qs_;
  H_.bottomRightCorner(n, n) = -As_.transpose();
  const double hnorm = H_.norm();
  T_ = H_;
  if (!RealSchurInPlace(T_, U_, true)) {
    Fail(CareStatus::kNotConverged, "the QR algorithm did not converge on the Hamiltonian");
    return;
  }

  char what[256];
  for (int i = 0; i < N;) {
    const bool pair = i + 1 < N && T_(i + 1, i) != 0.0;
    const double re = pair ? 0.5 * (T_(i, i) + T_(i + 1, i + 1)) : T_(i, i);
    if (std::abs(re) <= options_.axis_tolerance * hnorm) {
      double im = 0.0;
      if (pair) {
        const double p = 0.5 * (T_(i, i) - T_(i + 1, i + 1));
        const double disc = p * p + T_(i, i + 1) * T_(i + 1, i);
        im = disc < 0.0 ? std::sqrt(-disc) : 0.0;
      }
      std::snprintf(what, sizeof what,
                    "the Hamiltonian has the eigenvalue %.6g%+.6gi on the imaginary axis "
                    "(|Re λ| ≤ %.3g·‖H‖_F): no stabilizing solution",
                    re, im, options_.axis_tolerance);
      Diagnose(CareStatus::kHamiltonianEigenvalueOnAxis, what);
      return;
    }
    i += pair ? 2 : 1;
  }

  const int stable = ReorderSchurStableFirst(T_, U_);
  if (stable < 0) {
    Fail(CareStatus::kIllConditioned,
         "the Schur form of the Hamiltonian could not be reordered stably (a block swap failed "
         "LAPACK's stability test: stable and unstable eigenvalues nearly coincide)");
    return;
  }
  if (stable != n) {
    std::snprintf(what, sizeof what,
                  "the Hamiltonian has %d eigenvalues with Re λ < 0, not n = %d: eigenvalues on "
                  "or near the imaginary axis",
                  stable, n);
    Diagnose(CareStatus::kHamiltonianEigenvalueOnAxis, what);
    return;
  }

  // P = U21·U11⁻¹ (balanced coordinates).
  work1_ = U_.topLeftCorner(n, n);
  u11_lu_.compute(work1_);
  work2_ = u11_lu_.inverse();
  const double cond = work1_.cwiseAbs().colwise().sum().maxCoeff() *
                      work2_.cwiseAbs().colwise().sum().maxCoeff();
  result_.u11_condition = cond;
  if (!std::isfinite(cond) || cond > options_.max_u11_condition) {
    std::snprintf(what, sizeof what,
                  "U11 of the stable Schur basis is singular to working precision (cond₁ = "
                  "%.3g > %.3g): the stable subspace is not the graph of a matrix",
                  cond, options_.max_u11_condition);
    Diagnose(CareStatus::kIllConditioned, what);
    return;
  }
  Ps_.noalias() = U_.bottomLeftCorner(n, n).lazyProduct(work2_);
  Symmetrize(Ps_);
  // A − GP = U11·T11·U11⁻¹ up to the QR's backward error (the first block row of
  // H·[U11; U21] = [U11; U21]·T11): the basis of the refinement's chord steps, and T11's
  // eigenvalues (those of A − GP) the shift hints of the closed-loop QRs.
  Tc_ = T_.topLeftCorner(n, n);
  UpdateShiftHints();
  if (options_.chord_residual > 0.0) {
    Uc_ = work1_;
    Wc_ = work2_;
    chord_basis_ = true;
    basis_orthogonal_ = false;
  }

  const NewtonOutcome outcome = NewtonSteps(options_.max_refinement_iterations, false);
  if (outcome == NewtonOutcome::kSchurFailed) {
    Fail(CareStatus::kNotConverged, "the QR algorithm did not converge on A − BK");
    return;
  }
  // kUnstable (the Schur solution is not stabilizing to working precision) is diagnosed in
  // Finish() from the eigenvalues of the returned K.
  Finish();
}

void CareSolver::UnscaleAndGain() {
  const int n = n_;
  // Back to the caller's coordinates: P = σ·D⁻¹·Ps·D⁻¹ (exact, powers of two).
  // f_ij = σ/(dᵢdⱼ), a power of two, formed by products with exact reciprocals.
  double inv_d[kMaxCareStates];
  for (int i = 0; i < n; ++i) inv_d[i] = 1.0 / d_[i];
  result_.P.resize(n, n);
  for (int j = 0; j < n; ++j) {
    const double fj = sigma_ * inv_d[j];
    for (int i = 0; i < n; ++i) result_.P(i, j) = Ps_(i, j) * (fj * inv_d[i]);
  }
  const CareStateMatrix& P = result_.P;
  // K = R⁻¹B'P = L⁻ᵀ·W'·P.
  ThinProduct<true, false>(W_, P, work_mn_);
  // L'·K = W'P by back substitution (m ≤ 4 rows).
  const auto& L = llt_.matrixLLT();
  const int m = m_;
  result_.K.resize(m, n);
  for (int i = m - 1; i >= 0; --i) {
    for (int j = 0; j < n; ++j) {
      double v = work_mn_(i, j);
      for (int k = i + 1; k < m; ++k) v -= L(k, i) * result_.K(k, j);
      result_.K(i, j) = v / L(i, i);
    }
  }
  // Both relative residuals from one evaluation: with P = σ·D⁻¹·Ps·D⁻¹ every term of entry
  // (i, j) of A'P, PGP and Q is the balanced one times σ/(dᵢdⱼ), a power of two, so the
  // caller's pieces are the balanced ones scaled entrywise, exactly (as for P above).
  // The last residual evaluation of NewtonSteps was for Ps_ unless its last step was
  // rejected (pieces_of_ps_): then work1_ = As'Ps, work2_ = Ps·Gs·Ps and residual_ are the
  // pieces of Ps_ already (the same bytes a new evaluation would give).
  const CareStateMatrix* residual = &residual_;
  if (pieces_of_ps_) {
    result_.balanced_residual = balanced_residual_;
  } else {
    result_.balanced_residual = BalancedResidual(Ps_, residual_new_);
    residual = &residual_new_;
  }
  pieces_of_ps_ = false;  // work1_ is scratch from here on
  double atp_sq = 0.0, pgp_sq = 0.0, res_sq = 0.0;
  for (int j = 0; j < n; ++j) {
    for (int i = 0; i < n; ++i) {
      const double f = sigma_ * inv_d[j] * inv_d[i];
      const double a = f * work1_(i, j), g = f * work2_(i, j), r = f * (*residual)(i, j);
      atp_sq += a * a;
      pgp_sq += g * g;
      res_sq += r * r;
    }
  }
  const double den = 2.0 * std::sqrt(atp_sq) + std::sqrt(pgp_sq) + Q_.norm();
  result_.relative_residual = den > 0.0 ? std::sqrt(res_sq) / den : 0.0;
}

bool CareSolver::PolishInOriginalCoordinates() {
  // The Frobenius-relative residual is not invariant under the balancing D: when the caller's
  // residual is much worse than the balanced one, Newton steps on the caller's data reduce
  // it (CAREX 2.7: 2e-11 → 1e-15). The κ estimate stays the balanced one.
  As_ = A_;
  Qs_ = Q_;
  qs_norm_valid_ = false;
  Ws_ = W_;
  ThinProduct<false, true>(W_, W_, Gs_);
  sigma_ = 1.0;
  d_.setOnes(n_);
  Ps_ = result_.P;
  chord_basis_ = false;  // the basis at hand is of the balanced problem
  const NewtonOutcome outcome = NewtonSteps(options_.max_refinement_iterations, false);
  if (outcome == NewtonOutcome::kSchurFailed) return false;
  UnscaleAndGain();
  return FinalSchurOfClosedLoop() == 0;
}

void CareSolver::Finish() {
  const int n = n_;
  UnscaleAndGain();

  // Closed loop A − BK, similar to As − Gs·Ps (balanced), and the condition estimate.
  const int s = FinalSchurOfClosedLoop();
  if (s == 2) {
    Fail(CareStatus::kNotConverged, "the QR algorithm did not converge on A − BK");
    return;
  }
  if (s == 0) {
    // ‖Ω⁻¹(I)‖_F = ‖Y‖_F with Tc'Y + YTc = −I (Uc orthogonal).
    Y_ = -LyapunovMatrix::Identity(n, n);
    SolveQuasiTriangularLyapunov(Tc_, Y_);
    const double omega = Y_.norm();
    const double pn = Ps_.norm();
    if (!qs_norm_valid_) {
      qs_norm_ = Qs_.norm();
      qs_norm_valid_ = true;
    }
    result_.condition_estimate =
        pn > 0.0 ? omega * (qs_norm_ + 2.0 * As_.norm() * pn + Gs_.norm() * pn * pn) / pn
                 : 0.0;
    if (options_.balance &&
        result_.relative_residual > kPolishRatio * result_.balanced_residual &&
        result_.relative_residual > options_.residual_tolerance) {
      if (!PolishInOriginalCoordinates()) {
        Fail(CareStatus::kNotConverged, "the QR algorithm did not converge on A − BK");
        return;
      }
    }
  }
  result_.closed_loop_eigenvalues = hints_;  // λ(Tc_), extracted when Tc_ was set
  if (closed_loop_max_real_ >= 0.0) {
    char what[256];
    std::snprintf(what, sizeof what,
                  "A − BK is not stable (max Re λ = %.3g): no stabilizing solution to working "
                  "precision",
                  closed_loop_max_real_);
    Diagnose(CareStatus::kIllConditioned, what);
    return;
  }

  if (!(result_.condition_estimate <= options_.max_condition_estimate)) {
    Fail(CareStatus::kIllConditioned,
         "the Riccati equation is ill-conditioned (condition estimate %.3g > %.3g); P is "
         "returned but may have no correct digits (relative residual %.3g)",
         result_.condition_estimate, options_.max_condition_estimate,
         result_.relative_residual);
    return;
  }
  if (!(result_.relative_residual <= options_.acceptable_residual)) {
    Fail(CareStatus::kNotConverged,
         "the relative residual %.3g exceeds acceptable_residual = %.3g after %d Newton steps",
         result_.relative_residual, options_.acceptable_residual, result_.newton_iterations);
    return;
  }
  result_.status = CareStatus::kOk;
  if (result_.path == CarePath::kWarm)
    result_.message.assign("solved (warm path)");
  else if (result_.warm_start_rejected)
    result_.message.assign("solved (cold path; the warm start was rejected)");
  else
    result_.message.assign("solved (cold path)");
}

const CareResult& CareSolver::Solve(const Eigen::Ref<const Eigen::MatrixXd>& A,
                                    const Eigen::Ref<const Eigen::MatrixXd>& B,
                                    const Eigen::Ref<const Eigen::MatrixXd>& Q,
                                    const Eigen::Ref<const Eigen::MatrixXd>& R) {
  hints_.resize(0);  // a cold solve uses no hint from an earlier solve
  if (!Prepare(A, B, Q, R, nullptr)) return result_;
  ComputeScaling();
  SolveCold();
  scaling_reusable_ = options_.balance && result_.ok();
  scaled_n_ = n_;
  return result_;
}

const CareResult& CareSolver::SolveWarm(const Eigen::Ref<const Eigen::MatrixXd>& A,
                                        const Eigen::Ref<const Eigen::MatrixXd>& B,
                                        const Eigen::Ref<const Eigen::MatrixXd>& Q,
                                        const Eigen::Ref<const Eigen::MatrixXd>& R,
                                        const Eigen::Ref<const Eigen::MatrixXd>& K0) {
  // The previous solve's closed loop is the nearest Schur form at hand for Kleinman's QR.
  if (result_.ok())
    hints_ = result_.closed_loop_eigenvalues;
  else
    hints_.resize(0);
  if (!Prepare(A, B, Q, R, &K0)) return result_;
  // The warm path follows a sequence of slowly varying problems (the frozen times of a run):
  // the previous solve's balancing serves again, which saves the balancing sweeps. The cold
  // fallback balances afresh.
  const bool reused = scaling_reusable_ && scaled_n_ == n_;
  if (reused) {
    ApplyPreviousScaling();
  } else {
    ComputeScaling();
  }
  // V = L'·K0·D/√σ, so that Bs·K0s = Ws·V and K0s'·R·K0s/σ = V'V in balanced coordinates.
  const auto& L = llt_.matrixLLT();
  const double root_sigma = std::sqrt(sigma_);
  V_.resize(m_, n_);
  for (int j = 0; j < n_; ++j) {
    const double f = d_[j] / root_sigma;
    for (int i = 0; i < m_; ++i) {
      double v = 0.0;
      for (int k = i; k < m_; ++k) v += L(k, i) * K0_(k, j);  // (L'·K0)(i, j)
      V_(i, j) = v * f;
    }
  }
  NewtonOutcome outcome = NewtonSteps(options_.max_newton_iterations, true);
  // A step that does not lower the residual is the rounding floor only near the solution: far
  // from it (a poor warm start, where Newton–Kleinman's residual need not fall monotonically)
  // it is a failed warm start.
  if (outcome == NewtonOutcome::kStagnated &&
      !(balanced_residual_ <= options_.acceptable_residual)) {
    outcome = NewtonOutcome::kMaxIterations;
  }
  if (outcome == NewtonOutcome::kConverged || outcome == NewtonOutcome::kStagnated) {
    result_.path = CarePath::kWarm;
    Finish();
    if (result_.status != CareStatus::kNotConverged || !options_.warm_fallback_to_cold) {
      scaling_reusable_ = options_.balance && result_.ok();
      scaled_n_ = n_;
      return result_;
    }
    outcome = NewtonOutcome::kMaxIterations;  // not accepted after all: solve cold
  }
  if (!options_.warm_fallback_to_cold) {
    result_.path = CarePath::kWarm;
    if (outcome == NewtonOutcome::kUnstable)
      Fail(CareStatus::kNotConverged,
           "Newton–Kleinman from K0 stopped: the closed loop is not stable (max Re λ = %.3g) "
           "and warm_fallback_to_cold is off",
           closed_loop_max_real_);
    else
      Fail(CareStatus::kNotConverged,
           "Newton–Kleinman from K0 did not converge in %d steps (residual %.3g) and "
           "warm_fallback_to_cold is off",
           options_.max_newton_iterations, balanced_residual_);
    return result_;
  }
  result_.warm_start_rejected = true;
  if (reused) ComputeScaling();
  SolveCold();
  scaling_reusable_ = options_.balance && result_.ok();
  scaled_n_ = n_;
  return result_;
}

}  // namespace icestab
