// SPDX-License-Identifier: GPL-3.0-or-later
#pragma once
/// @file The normal-equations form of the QP solver's KKT system (QpKktForm::kNormalEquations;
/// docs/qp.md, "KKT forms"). For the augmented matrix of qp_kkt.hpp,
///
///     K = [ Φ   Ã' ]     Φ = H + diag(simple-bound weights) + δI  (n×n),
///         [ Ã  −E  ]     Ã = [A; C_b],  E = diag(δ on A's rows, 1/d + δ on C_b's rows),
///
/// the primal block is eliminated: Φ is block diagonal over the connected components of H's
/// pattern (each factored densely, Φ_b = L_b·L_b'), and the Schur complement
///
///     Y = Ã·Φ⁻¹·Ã' + E = Σ_b W_b'·W_b + E,   W_b = L_b⁻¹·Ã_b'   (Ã_b: Ã's columns of block b),
///
/// symmetric positive definite, is ordered by SuiteSparse AMD and factored by SuiteSparse LDL
/// (symbolic once per pattern, numeric once per Factor). A solve of K·(x, w) = (r, t):
/// Y·w = Ã·Φ⁻¹·r − t, then x = Φ⁻¹·(r − Ã'·w). Everything is read from K's own compressed
/// columns, so the iterative refinement against K (qp_kkt.cpp) is the same for both forms.
/// Internal to the control library.

#include <vector>

namespace icestab::qp_detail {

class NormalEquations {
 public:
  /// Sets up the form for the KKT matrix K (nk×nk, CSC with both triangles, sorted rows; the
  /// first n rows/columns primal, K's lower-right block diagonal): Φ's blocks from K's
  /// upper-left pattern, Y's pattern, AMD's order of Y and ldl_symbolic. Allocates. Returns
  /// false (nothing usable) when a connected component of Φ's pattern has more than
  /// max_block variables or AMD rejects Y's pattern.
  bool Analyze(int n, int nk, const std::vector<int>& kp, const std::vector<int>& ki,
               int max_block);

  /// Factors Φ's blocks and Y from K's values kx (the layout given to Analyze). Allocates
  /// nothing. False when a block of Φ is not numerically positive definite or Y's LDL'
  /// factorization meets a pivot ≤ 0 (Y is SPD in exact arithmetic).
  bool Factor(const std::vector<double>& kx);

  /// x = K⁻¹·rhs (nk entries each) with the last factors. Allocates nothing.
  void Solve(const double* rhs, double* x);

  int blocks() const { return static_cast<int>(block_start_.size()) - 1; }
  int largest_block() const { return largest_block_; }

 private:
  int n_ = 0;  // primal variables
  int q_ = 0;  // rows of Ã (K's rows n … nk−1)
  int largest_block_ = 0;
  // Blocks: the variables of block b are var_[block_start_[b] … block_start_[b+1]), ascending;
  // its Ã rows (K index − n) are row_[row_start_[b] … row_start_[b+1]), ascending.
  std::vector<int> block_start_, var_, row_start_, row_;
  std::vector<int> pinv_;      // row i of Ã is row pinv_[i] of Y as stored (AMD's order)
  std::vector<int> row_perm_;  // row_ mapped through pinv_
  // Dense storage per block: Φ_b / L_b (nb×nb, column-major) at phi_offset_[b]; Ã_b, then
  // W_b' = Ã_b·L_b'⁻¹ in its place (rb×nb, column-major: column c over the block's rows), at
  // w_offset_[b].
  std::vector<int> phi_offset_, w_offset_;
  std::vector<double> phi_, w_;
  std::vector<double> gram_, t_;  // a block's W_b'·W_b (rb×rb) and a vector of its rows
  // Gathers from K's values: kx[phi_src_[k]] → phi_[phi_dst_[k]] (Φ's lower triangles),
  // kx[w_src_[k]] → w_[w_dst_[k]] (Ã's entries), kx[e_src_[i]] → −E_i (K's lower-right diagonal).
  std::vector<int> phi_src_, phi_dst_, w_src_, w_dst_, e_src_;
  // Y in AMD's order, upper triangle, CSC; y_pos_ (per block, its lower triangle in the loop
  // order of Factor) and y_diag_ (per row of Ã) say where the sums go.
  std::vector<int> yp_, yi_, y_pos_, y_pos_start_, y_diag_;
  std::vector<double> yx_;
  // LDL of Y (no permutation: Y is stored permuted).
  std::vector<int> lp_, parent_, lnz_, flag_, pattern_, li_;
  std::vector<double> lx_, d_, work_;
  std::vector<double> s_, ry_;  // solve temporaries: L_b⁻¹·r (n, block order), Y's right side
};

}  // namespace icestab::qp_detail
