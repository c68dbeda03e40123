// SPDX-License-Identifier: GPL-3.0-or-later
#pragma once
/// @file The KKT system of the interior-point QP solver (src/control/qp.cpp), in augmented
/// form with one row per bounded row of C that has more than one entry:
///
///     K(d) = [ H + diag(d_s·c_s²) + δI   A'    C_b'           ]
///            [ A                        −δI    0              ]
///            [ C_b                       0    −diag(1/d) − δI ]     (n + p + mb)×(n + p + mb),
///
/// C_b the mb bounded rows of C with two or more entries, d > 0 their weights; a bounded row
/// with a single entry c·z_j (a simple bound) is condensed instead: d·c² on z_j's diagonal.
/// Eliminating the last block gives the condensed matrix H + C'·diag(d)·C; the augmented form
/// keeps the large weights of active general rows (d → ∞) out of the sums, where they would
/// cancel (a simple bound's weight only adds to one diagonal entry, nothing cancels).
/// Quasi-definite for δ > 0, so an L·D·L' factorization exists in any order: SuiteSparse AMD
/// orders it once per pattern, SuiteSparse LDL factors it (symbolic once per pattern, numeric
/// per call of Factor); solves refine iteratively against K(d) with δ = 0. In the
/// normal-equations form (qp_normal.hpp) the factorization is that of the Schur complement of
/// K's primal block instead, and the refinement against K(d) is the same. Internal to the
/// control library.

#include <Eigen/Core>
#include <vector>

#include "icestab/control/qp.hpp"
#include "qp_condensed.hpp"
#include "qp_normal.hpp"

namespace icestab::qp_detail {

class KktSystem {
 public:
  /// Builds the pattern of K from those of H (upper triangle), A and the rows of C flagged in
  /// bounded (m entries; those with one entry condensed), the AMD ordering and the symbolic
  /// factorization, in the form asked for (the augmented one when H has a connected
  /// component larger than kMaxNormalEquationsBlock: form() says which). Allocates. Returns
  /// false if AMD rejects the pattern.
  bool Analyze(const QpProblem& problem, const std::vector<char>& bounded, QpKktForm form);

  /// The form the last Analyze set up.
  QpKktForm form() const { return form_; }

  /// Loads the values of H, A and C for the factorizations that follow.
  void LoadValues(const QpProblem& problem);

  /// Sets the regularization of the factorizations that follow: +primal on the z block, −dual
  /// on the others (the augmented form uses one δ for both; refinement removes both).
  void SetRegularization(double primal, double dual) {
    delta_primal_ = primal;
    delta_dual_ = dual;
  }

  /// The condensed form's cap on the weights of general rows, relative to max(1, max_i H_ii)
  /// (QpOptions::condensed_weight_cap; read at LoadValues).
  void SetWeightCap(double relative) { weight_cap_relative_ = relative; }

  /// Forms K(d) for the row weights d (m entries; those of bounded rows > 0) and factors it.
  /// Allocates nothing. Returns false on a zero pivot or a factor of the wrong inertia (the
  /// pivots of z positive, all others negative).
  bool Factor(const Eigen::VectorXd& d);

  /// Solves the condensed system of the last factor,
  ///     (H + C'·diag(d)·C)·dz + A'·dy = f − C'·q,    A·dz = e,
  /// (q has m entries, zero on unbounded rows) through K(d), with at most max_refinement
  /// steps of iterative refinement against K(d) without δ. Allocates nothing.
  void Solve(const Eigen::VectorXd& f, const Eigen::VectorXd& e, const Eigen::VectorXd& q,
             int max_refinement, Eigen::VectorXd* dz, Eigen::VectorXd* dy);

  int numeric_count() const { return numeric_count_; }
  void ResetCount() { numeric_count_ = 0; }

 private:
  void SolveWithFactor(const double* rhs, double* x);
  double Residual(const Eigen::VectorXd& x);

  QpKktForm form_ = QpKktForm::kAugmented;
  NormalEquations normal_;  // the factorization in the normal-equations form
  CondensedHessian condensed_;  // the factorization in the condensed form
  double weight_cap_relative_ = 1e12, weight_cap_ = 1e12;  // the condensed form's cap
  int n_ = 0;   // primal size
  int p_ = 0;   // equalities
  int nk_ = 0;  // n + p + mb
  double delta_primal_ = 0.0, delta_dual_ = 0.0;
  std::vector<int> kkt_row_;  // row i of C → its index in K (−1: unbounded or simple row)
  // The bounded rows of C with a single stored entry (simple bounds, condensed into the
  // diagonal): the row, that entry's index in C's values, its column, its value.
  std::vector<int> simple_row_, simple_entry_, simple_column_;
  std::vector<double> simple_value_;
  // K in CSC (both triangles): column pointers, row indices, values; the values of H, A, C.
  std::vector<int> kp_, ki_;
  std::vector<double> kx_, kbase_;
  // Where each stored entry of H, A and C lands in K and in its mirror (−1: on the diagonal
  // or a row of C without bounds), and where K's diagonal is.
  std::vector<int> h_pos_, h_mirror_pos_, a_pos_, a_mirror_pos_, c_pos_, c_mirror_pos_, diag_pos_;
  // LDL: ordering, elimination tree, factor and work arrays.
  std::vector<int> perm_, perm_inv_, lp_, parent_, lnz_, flag_, pattern_, li_;
  std::vector<double> lx_, diag_, work_;
  Eigen::VectorXd d_inverse_;  // 1/d of the bounded rows, in K's order
  Eigen::VectorXd rhs_, x_, residual_, scale_, correction_;
  int numeric_count_ = 0;
};

}  // namespace icestab::qp_detail
