// SPDX-License-Identifier: GPL-3.0-or-later
#pragma once
/// @file Test and benchmark helpers for the CARE solver: independent checks (long-double
/// residual, eigenvalues of A − BK computed here), the SLICOT sb02md reference, the CAREX
/// benchmark examples rebuilt from their published definitions (Abels & Benner, CAREX 2.0,
/// SLICOT Working Note 1999-14; data as in SLICOT's BB01AD), and the servo-augmented
/// aircraft-like system of the benchmarks. Allocates freely; not for the hot path.

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <Eigen/Eigenvalues>
#include <Eigen/LU>

extern "C" void sb02md_(const char* dico, const char* hinv, const char* uplo, const char* scal,
                        const char* sort, const int* n, double* a, const int* lda, double* g,
                        const int* ldg, double* q, const int* ldq, double* rcond, double* wr,
                        double* wi, double* s, const int* lds, double* u, const int* ldu,
                        int* iwork, double* dwork, const int* ldwork, int* bwork, int* info,
                        std::size_t, std::size_t, std::size_t, std::size_t, std::size_t);

namespace icestab::care_test {

struct CareProblem {
  std::string name;
  Eigen::MatrixXd A, B, Q, R;
  std::optional<Eigen::MatrixXd> X;  ///< exact solution, when published
};

/// Independent properties of a claimed solution (P, K), in long double where it matters.
struct SolutionCheck {
  double relative_residual = 0;  ///< brief's formula, long double, G from an LDLT of R
  double asymmetry = 0;          ///< max|P − P'|
  double min_eigenvalue = 0;     ///< λ_min(P) / max(1, ‖P‖₂)
  double max_real_closed_loop = 0;  ///< max Re λ(A − BK), EigenSolver on A − BK formed here
  double gain_consistency = 0;   ///< ‖RK − B'P‖_F / (‖R‖‖K‖ + ‖B‖‖P‖)
};

inline SolutionCheck Check(const CareProblem& p, const Eigen::MatrixXd& P,
                           const Eigen::MatrixXd& K) {
  using LMat = Eigen::Matrix<long double, Eigen::Dynamic, Eigen::Dynamic>;
  SolutionCheck c;
  const LMat A = p.A.cast<long double>(), B = p.B.cast<long double>();
  const LMat Q = p.Q.cast<long double>(), R = p.R.cast<long double>();
  const LMat X = P.cast<long double>();
  const LMat G = B * R.ldlt().solve(B.transpose());
  const LMat AtP = A.transpose() * X;
  const LMat PA = X * A;
  const LMat PGP = X * G * X;
  const LMat res = AtP + PA - PGP + Q;
  const long double den = AtP.norm() + PA.norm() + PGP.norm() + Q.norm();
  c.relative_residual = den > 0 ? static_cast<double>(res.norm() / den) : 0.0;
  c.asymmetry = (P - P.transpose()).cwiseAbs().maxCoeff();
  const Eigen::MatrixXd Ps = 0.5 * (P + P.transpose());
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(Ps, Eigen::EigenvaluesOnly);
  const double pnorm = es.eigenvalues().cwiseAbs().maxCoeff();
  c.min_eigenvalue = es.eigenvalues().minCoeff() / std::max(1.0, pnorm);
  Eigen::EigenSolver<Eigen::MatrixXd> cl(p.A - p.B * K, false);
  c.max_real_closed_loop = cl.eigenvalues().real().maxCoeff();
  const LMat Kl = K.cast<long double>();
  const long double gden = R.norm() * Kl.norm() + B.norm() * X.norm();
  c.gain_consistency =
      gden > 0 ? static_cast<double>((R * Kl - B.transpose() * X).norm() / gden) : 0.0;
  return c;
}

/// P from SLICOT sb02md (Laub's Schur method, general scaling, stable eigenvalues first).
/// @returns sb02md's INFO (0 = success).
inline int SlicotCare(const CareProblem& p, Eigen::MatrixXd& P) {
  const int n = static_cast<int>(p.A.rows());
  const int n2 = 2 * n;
  Eigen::MatrixXd a = p.A;
  Eigen::MatrixXd g = p.B * p.R.llt().solve(p.B.transpose());
  P = p.Q;
  double rcond = 0;
  std::vector<double> wr(n2), wi(n2), s(n2 * n2), u(n2 * n2);
  const int ldwork = std::max(2, 6 * n) + 64 * n2;
  std::vector<double> dwork(ldwork);
  std::vector<int> iwork(n2), bwork(n2);
  int info = 0;
  sb02md_("C", "D", "U", "G", "S", &n, a.data(), &n, g.data(), &n, P.data(), &n, &rcond,
          wr.data(), wi.data(), s.data(), &n2, u.data(), &n2, iwork.data(), dwork.data(), &ldwork,
          bwork.data(), &info, 1, 1, 1, 1, 1);
  return info;
}

/// Servo-augmented aircraft-like system (n = 7, m = 2): a random stable 5×5 A with two
/// integrators of outputs h and u, Ā = [[0, C], [0, A]], B̄ = [[0], [B]], and the paper's
/// weights Q = diag(1e-11, 5e-13, 0.2, 40, 0.2, 0.2, 1e-6), R = diag(40, 4000).
inline CareProblem ServoProblem(std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> normal(0.0, 1.0);
  std::uniform_real_distribution<double> uniform(0.1, 1.0);
  Eigen::MatrixXd a5(5, 5), b5(5, 2);
  for (int j = 0; j < 5; ++j)
    for (int i = 0; i < 5; ++i) a5(i, j) = normal(rng);
  for (int j = 0; j < 2; ++j)
    for (int i = 0; i < 5; ++i) b5(i, j) = normal(rng);
  const double shift = Eigen::EigenSolver<Eigen::MatrixXd>(a5, false).eigenvalues().real().maxCoeff();
  a5 -= (shift + uniform(rng)) * Eigen::MatrixXd::Identity(5, 5);
  CareProblem p;
  p.name = "servo_" + std::to_string(seed);
  p.A = Eigen::MatrixXd::Zero(7, 7);
  p.A(0, 2 + 0) = 1.0;  // ∫(h − h_ref)
  p.A(1, 2 + 4) = 1.0;  // ∫(u − u_ref)
  p.A.bottomRightCorner(5, 5) = a5;
  p.B = Eigen::MatrixXd::Zero(7, 2);
  p.B.bottomRows(5) = b5;
  Eigen::VectorXd q(7);
  q << 1e-11, 5e-13, 0.2, 40, 0.2, 0.2, 1e-6;
  p.Q = q.asDiagonal();
  p.R = Eigen::Vector2d(40.0, 4000.0).asDiagonal();
  return p;
}

/// The CAREX examples that need no data file and fit n ≤ 16, m ≤ 4, with their default
/// parameters unless a parameter is given in the name (BB01AD, SLICOT 5.7).
inline std::vector<CareProblem> CarexProblems() {
  using Eigen::MatrixXd;
  std::vector<CareProblem> out;
  auto add = [&out](std::string name, MatrixXd A, MatrixXd B, MatrixXd Q, MatrixXd R,
                    std::optional<MatrixXd> X = std::nullopt) {
    out.push_back({std::move(name), std::move(A), std::move(B), std::move(Q), std::move(R),
                   std::move(X)});
  };
  auto one = [] { return MatrixXd::Ones(1, 1); };
  {  // 1.1 Laub 1979 Ex. 1
    MatrixXd A(2, 2), B(2, 1), X(2, 2);
    A << 0, 1, 0, 0;
    B << 0, 1;
    X << 2, 1, 1, 2;
    add("carex_1_1", A, B, Eigen::Vector2d(1, 2).asDiagonal(), one(), X);
  }
  {  // 1.2 Laub 1979 Ex. 2: uncontrollable-unobservable data
    MatrixXd A(2, 2), B(2, 1), W(2, 2);
    A << 4, 3, -4.5, -3.5;
    B << 1, -1;
    W << 9, 6, 6, 4;
    add("carex_1_2", A, B, W, one(), (1 + std::sqrt(2.0)) * W);
  }
  for (double eps : {1e-6, 1.0}) {  // 2.1 Arnold/Laub 1984 Ex. 1: unstabilizable as ε → 0
    MatrixXd A(2, 2), B(2, 1), X(2, 2);
    A << 1, 0, 0, -2;
    B << eps, 0;
    const double t = std::hypot(1.0, eps);
    X(0, 0) = (1 + t) / eps / eps;
    X(1, 0) = X(0, 1) = 1 / (2 + t);
    const double tt = eps * X(0, 1);
    X(1, 1) = (1 - tt) * (1 + tt) / 4;
    add("carex_2_1_eps" + std::to_string(eps), A, B, MatrixXd::Ones(2, 2), one(), X);
  }
  for (double eps : {1e-8, 1e-2}) {  // 2.2 Arnold/Laub Ex. 3: R singular as ε → 0
    MatrixXd A(2, 2), B(2, 2), R(2, 2), C(1, 2);
    A << -0.1, 0, 0, -0.02;
    B << 0.1, 0, 0.001, 0.01;
    R << 1 + eps, 1, 1, 1;
    C << 10, 100;
    add("carex_2_2_eps" + std::to_string(eps), A, B, C.transpose() * C, R);
  }
  for (double eps : {1e6, 1.0}) {  // 2.3 Kenney/Laub/Wette Ex. 2: ill-conditioned as ε → ∞
    MatrixXd A(2, 2), B(2, 1), X(2, 2);
    A << 0, eps, 0, 0;
    B << 0, 1;
    const double t = std::sqrt(1 + 2 * eps);
    X << t / eps, 1, 1, t;
    add("carex_2_3_eps" + std::to_string(eps), A, B, MatrixXd::Identity(2, 2), one(), X);
  }
  for (double eps : {1e-7, 1.0}) {  // 2.4 Bai/Qian: ill-conditioned Hamiltonian as ε → 0
    MatrixXd A(2, 2), X(2, 2);
    const double t = eps + 1;
    A << t, 1, 1, t;
    X(0, 0) = (2 * t + std::sqrt(2.0) * (std::sqrt(t * t + 1) + eps)) / 2;
    X(1, 1) = X(0, 0);
    X(1, 0) = X(0, 1) = X(0, 0) / (X(0, 0) - t);
    add("carex_2_4_eps" + std::to_string(eps), A, MatrixXd::Identity(2, 2),
        eps * eps * MatrixXd::Identity(2, 2), MatrixXd::Identity(2, 2), X);
  }
  for (double eps : {1e-3, 1.0}) {  // 2.5 Laub 1992 H∞: eigenvalues ±ε ± i (Q indefinite)
    MatrixXd A(2, 2), B(2, 1), W(2, 2), X(2, 2);
    A << 3 - eps, 1, 4, 2 - eps;
    B << 1, 1;
    W << 4 * eps - 11, 2 * eps - 5, 2 * eps - 5, 2 * eps - 2;
    X << 2, 1, 1, 1;
    add("carex_2_5_eps" + std::to_string(eps), A, B, W, one(), X);
  }
  for (double eps : {1e6, 1e2}) {  // 2.6 Petkov et al.: badly scaled Hamiltonian as ε → ∞
    MatrixXd V = MatrixXd::Identity(3, 3) - (2.0 / 3.0) * MatrixXd::Ones(3, 3);
    MatrixXd A = V * Eigen::Vector3d(eps, 2 * eps, 3 * eps).asDiagonal() * V;
    MatrixXd Q = V * Eigen::Vector3d(1 / eps, 1, eps).asDiagonal() * V;
    const double t = eps * eps;
    Eigen::Vector3d x(t + std::sqrt(t * t + 1), 2 * t + std::sqrt(4 * t * t + eps),
                      3 * t + eps * std::sqrt(9 * t + 1));
    MatrixXd X = V * x.asDiagonal() * V;
    add("carex_2_6_eps" + std::to_string(eps), A, MatrixXd::Identity(3, 3), Q,
        eps * MatrixXd::Identity(3, 3), X);
  }
  {  // 2.7 Chow/Kokotovic: magnetic tape control system, ε = 1e-6
    const double eps = 1e-6;
    MatrixXd A = MatrixXd::Zero(4, 4), B = MatrixXd::Zero(4, 1), C = MatrixXd::Zero(2, 4);
    A(0, 1) = 0.4;
    A(1, 2) = 0.345;
    A(2, 1) = -0.524 / eps;
    A(2, 2) = -0.465 / eps;
    A(2, 3) = 0.262 / eps;
    A(3, 3) = -1 / eps;
    B(3, 0) = 1 / eps;
    C(0, 0) = 1;
    C(1, 2) = 1;
    add("carex_2_7", A, B, C.transpose() * C, one());
  }
  {  // 2.8 Arnold/Laub Ex. 2: poor separation of the closed-loop spectrum, ε = 1e-6
    const double eps = 1e-6;
    MatrixXd A(4, 4);
    A << -eps, 1, 0, 0, -1, -eps, 0, 0, 0, 0, eps, 1, 0, 0, -1, eps;
    add("carex_2_8", A, MatrixXd::Ones(4, 1), MatrixXd::Ones(4, 4), one());
  }
  {  // 3.1 Laub 1979 Ex. 4: string of high-speed vehicles, l = 4 (n = 7, m = 4)
    const int l = 4, n = 2 * l - 1;
    MatrixXd A = MatrixXd::Zero(n, n), B = MatrixXd::Zero(n, l), C = MatrixXd::Zero(l - 1, n);
    for (int i = 1; i <= n; ++i) {
      if (i % 2 == 1) {
        A(i - 1, i - 1) = -1;
        B(i - 1, (i + 1) / 2 - 1) = 1;
      } else {
        A(i - 1, i - 2) = 1;
        A(i - 1, i) = -1;
        C(i / 2 - 1, i - 1) = 1;
      }
    }
    add("carex_3_1_l4", A, B, 10.0 * C.transpose() * C, MatrixXd::Identity(l, l));
  }
  for (int n : {5, 10, 16}) {  // 4.1 Laub 1979 Ex. 6: ill-conditioned as n grows (q = r = 1)
    MatrixXd A = MatrixXd::Zero(n, n), B = MatrixXd::Zero(n, 1), Q = MatrixXd::Zero(n, n);
    for (int i = 0; i + 1 < n; ++i) A(i, i + 1) = 1;
    B(n - 1, 0) = 1;
    Q(0, 0) = 1;
    add("carex_4_1_n" + std::to_string(n), A, B, Q, one());
  }
  {  // 4.2 Rosen/Wang: LQ control of 1-D heat flow, n = 16, a = 0.01, b = c = 1
    const int n = 16;
    const double ap = n + 1, a = 0.01, b1 = 0.2, b2 = 0.3, g1 = 0.2, g2 = 0.3;
    MatrixXd K = MatrixXd::Zero(n, n), M = MatrixXd::Zero(n, n);
    for (int i = 0; i < n; ++i) {
      K(i, i) = -2 * a * ap;
      M(i, i) = 4 / (6 * ap);
      if (i + 1 < n) {
        K(i + 1, i) = K(i, i + 1) = a * ap;
        M(i + 1, i) = M(i, i + 1) = 1 / (6 * ap);
      }
    }
    auto hat = [ap](int i, double lo_in, double hi_in) {  // BB01AD's integral, i 1-based
      const double lo = std::max((i - 1) / ap, lo_in), hi = std::min((i + 1) / ap, hi_in);
      if (lo >= hi) return 0.0;
      double v = hi - lo;
      double t = std::min(hi, i / ap);
      if (lo < t) v += ap * (t * t - lo * lo) / 2 + i * (lo - t);
      t = std::max(lo, i / ap);
      if (t < hi) v -= ap * (hi * hi - t * t) / 2 + i * (t - hi);
      return v;
    };
    MatrixXd B(n, 1), C(1, n);
    for (int i = 1; i <= n; ++i) {
      B(i - 1, 0) = hat(i, b1, b2);
      C(0, i - 1) = hat(i, g1, g2);
    }
    const Eigen::LLT<MatrixXd> mass(M);
    add("carex_4_2_n16", mass.solve(K), mass.solve(B), C.transpose() * C, one());
  }
  {  // 4.3 Hench et al.: coupled springs, dashpots, masses; l = 8 (n = 16), μ = δ = 4, κ = 1
    const int l = 8, n = 2 * l;
    const double mu = 4, delta = 4, kappa = 1, t = kappa / mu;
    MatrixXd A = MatrixXd::Zero(n, n), B = MatrixXd::Zero(n, 2);
    A.topRightCorner(l, l).setIdentity();
    A(l, 0) = -t;
    A(l, 1) = t;
    A(n - 1, l - 2) = t;
    A(n - 1, l - 1) = -t;
    for (int i = 2; i <= l - 1; ++i) {
      A(l + i - 1, i - 1) = -2 * t;
      A(l + i - 1, i) = t;
      A(l + i - 1, i - 2) = t;
    }
    A.bottomRightCorner(l, l) = -(delta / mu) * MatrixXd::Identity(l, l);
    B(l, 0) = 1 / mu;
    B(n - 1, 1) = -1 / mu;
    add("carex_4_3_l8", A, B, MatrixXd::Identity(n, n), MatrixXd::Identity(2, 2));
  }
  return out;
}

}  // namespace icestab::care_test
