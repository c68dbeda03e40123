// SPDX-License-Identifier: GPL-3.0-or-later
#pragma once
/// @file The condensed form of the QP solver's KKT system (QpKktForm::kCondensed; docs/qp.md,
/// "KKT forms"), for problems without equality rows. For the augmented matrix of qp_kkt.hpp
/// with p = 0,
///
///     K = [ Φ    C_b' ]     Φ = H + diag(simple-bound weights) + δI  (n×n),
///         [ C_b  −E   ]     E = diag(1/d + δ)  (one entry per bounded general row of C),
///
/// the (diagonal) lower-right block is eliminated: the condensed Hessian
///
///     M = Φ + C_b'·W·C_b,   W = diag(1 / max(E_r, 1/w_max)),
///
/// symmetric positive definite, ordered by SuiteSparse AMD and factored by SuiteSparse LDL
/// (symbolic once per pattern, numeric once per Factor; for an MPC QP condensed to its inputs
/// M is dense). The cap w_max on the weights keeps the rank-one terms of active rows (whose
/// 1/E reaches 1e18) from swamping M's other entries: with it the factor is that of
/// K_c = [Φ C_b'; C_b −E_c], E_c = max(E, 1/w_max), which differs from K by at most 1/w_max
/// on the capped rows' diagonal, and the iterative refinement against K (qp_kkt.cpp) removes
/// the difference. A solve of K_c·(x, y) = (r, t): M·x = r + C_b'·W·t, y = W·(C_b·x − t).
/// Internal to the control library.

#include <vector>


namespace icestab::qp_detail {

class CondensedHessian {
 public:
  /// Sets up the form for the KKT matrix K (nk×nk, CSC with both triangles, sorted rows, the
  /// first n rows/columns primal, the rest rows of C_b with only their diagonal in K's
  /// lower-right block): M's pattern, AMD's order and ldl_symbolic. Allocates. False (nothing
  /// usable) when AMD rejects the pattern or K's layout is not that.
  bool Analyze(int n, int nk, const std::vector<int>& kp, const std::vector<int>& ki);

  /// Forms M from K's values kx (the layout given to Analyze; E_r = −K's diagonal) with the
  /// weights capped at w_max and factors it (one ldl_numeric call). Allocates nothing. False
  /// when M is not numerically positive definite.
  bool Factor(const std::vector<double>& kx, double w_max);

  /// x = K_c⁻¹·rhs (nk entries each) with the last factor. Allocates nothing.
  void Solve(const double* rhs, double* x);

 private:
  int n_ = 0;
  int q_ = 0;  // rows of C_b
  // Gathers: kx[phi_src_[k]] adds to M's value phi_dst_[k] (Φ's lower triangle); row r of
  // C_b has its entries at kx[row_src_[row_start_[r] … row_start_[r+1])] in columns
  // row_col_[…]; the products of its entries a ≤ b (in that order) go to M's values
  // pair_dst_[pair_start_[r] …]. e_src_[r]: K's diagonal entry of row r.
  std::vector<int> phi_src_, phi_dst_, row_start_, row_src_, row_col_, pair_start_, pair_dst_,
      e_src_;
  std::vector<double> w_, row_value_;  // W per row; C_b's entries (row_src_'s order)
  // M in AMD's order (perm_[k]: the variable at position k), upper triangle, CSC; its LDL'.
  std::vector<int> perm_, mp_, mi_, lp_, parent_, lnz_, flag_, pattern_, li_;
  std::vector<double> mx_, lx_, diag_, work_, b_;
};

}  // namespace icestab::qp_detail
