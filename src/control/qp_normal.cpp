// SPDX-License-Identifier: GPL-3.0-or-later
#include "qp_normal.hpp"

#include <Eigen/SparseCore>
#include <algorithm>
#include <cmath>
#include <numeric>

extern "C" {
#include <amd.h>
#include <ldl.h>
}

namespace icestab::qp_detail {
namespace {

using Triplet = Eigen::Triplet<double, int>;
using Pattern = Eigen::SparseMatrix<double, Eigen::ColMajor, int>;

// Position of entry (row, col) in CSC arrays with sorted row indices; the pattern holds it.
int Find(const std::vector<int>& cp, const std::vector<int>& ri, int row, int col) {
  const auto first = ri.begin() + cp[col];
  const auto last = ri.begin() + cp[col + 1];
  return static_cast<int>(std::lower_bound(first, last, row) - ri.begin());
}

// The root of v's set (union-find with path halving).
int Root(std::vector<int>* parent, int v) {
  std::vector<int>& p = *parent;
  while (p[v] != v) {
    p[v] = p[p[v]];
    v = p[v];
  }
  return v;
}

// In place, the lower Cholesky factor of the nb×nb column-major matrix a (its lower triangle
// read): right-looking, column by column. False when a pivot is not positive and finite.
bool DenseCholesky(int nb, double* a) {
  for (int j = 0; j < nb; ++j) {
    double* const cj = a + j * nb;
    const double pivot = cj[j];
    if (!(pivot > 0.0) || !std::isfinite(pivot)) return false;
    const double ljj = std::sqrt(pivot);
    cj[j] = ljj;
    for (int i = j + 1; i < nb; ++i) cj[i] /= ljj;
    for (int k = j + 1; k < nb; ++k) {
      double* const ck = a + k * nb;
      const double lkj = cj[k];
      for (int i = k; i < nb; ++i) ck[i] -= cj[i] * lkj;
    }
  }
  return true;
}

// y := y − a·x over n entries (the dense kernels' inner loop; no aliasing).
inline void SubtractScaled(int n, double a, const double* __restrict x, double* __restrict y) {
  for (int i = 0; i < n; ++i) y[i] -= a * x[i];
}

// x := L⁻¹·x for the lower factor l (nb×nb, column-major).
void ForwardSolve(int nb, const double* l, double* x) {
  for (int c = 0; c < nb; ++c) {
    const double* const lc = l + c * nb;
    const double xc = x[c] / lc[c];
    x[c] = xc;
    for (int i = c + 1; i < nb; ++i) x[i] -= lc[i] * xc;
  }
}

// x := L'⁻¹·x.
void BackwardSolve(int nb, const double* l, double* x) {
  for (int c = nb - 1; c >= 0; --c) {
    const double* const lc = l + c * nb;
    double sum = x[c];
    for (int i = c + 1; i < nb; ++i) sum -= lc[i] * x[i];
    x[c] = sum / lc[c];
  }
}

}  // namespace

bool NormalEquations::Analyze(int n, int nk, const std::vector<int>& kp, const std::vector<int>& ki,
                              int max_block) {
  n_ = n;
  q_ = nk - n;
  // Φ's blocks: the connected components of the pattern of K's upper-left n×n block.
  std::vector<int> parent(n);
  std::iota(parent.begin(), parent.end(), 0);
  for (int j = 0; j < n; ++j) {
    for (int e = kp[j]; e < kp[j + 1]; ++e) {
      const int i = ki[e];
      if (i < n && i != j) {
        const int ri = Root(&parent, i), rj = Root(&parent, j);
        if (ri != rj) parent[std::max(ri, rj)] = std::min(ri, rj);
      }
    }
  }
  std::vector<int> block_of(n), id(n, -1);
  int blocks = 0;
  for (int j = 0; j < n; ++j) {
    const int r = Root(&parent, j);
    if (id[r] < 0) id[r] = blocks++;
    block_of[j] = id[r];
  }
  block_start_.assign(blocks + 1, 0);
  for (int j = 0; j < n; ++j) ++block_start_[block_of[j] + 1];
  largest_block_ = 0;
  for (int b = 0; b < blocks; ++b) {
    largest_block_ = std::max(largest_block_, block_start_[b + 1]);
    block_start_[b + 1] += block_start_[b];
  }
  if (largest_block_ > max_block) return false;
  var_.assign(n, 0);
  std::vector<int> local(n), fill(block_start_.begin(), block_start_.end() - 1);
  for (int j = 0; j < n; ++j) {
    local[j] = fill[block_of[j]] - block_start_[block_of[j]];
    var_[fill[block_of[j]]++] = j;
  }

  // Per block, the rows of Ã its columns touch, and where Φ's and Ã's entries go.
  row_start_.assign(blocks + 1, 0);
  row_.clear();
  phi_offset_.assign(blocks + 1, 0);
  w_offset_.assign(blocks + 1, 0);
  phi_src_.clear();
  phi_dst_.clear();
  w_src_.clear();
  w_dst_.clear();
  std::vector<int> mark(q_, -1), local_row(q_, 0);
  for (int b = 0; b < blocks; ++b) {
    const int nb = block_start_[b + 1] - block_start_[b];
    for (int v = block_start_[b]; v < block_start_[b + 1]; ++v) {
      for (int e = kp[var_[v]]; e < kp[var_[v] + 1]; ++e) {
        const int i = ki[e] - n;
        if (i >= 0 && mark[i] != b) {
          mark[i] = b;
          row_.push_back(i);
        }
      }
    }
    std::sort(row_.begin() + row_start_[b], row_.end());
    row_start_[b + 1] = static_cast<int>(row_.size());
    const int rb = row_start_[b + 1] - row_start_[b];
    for (int r = 0; r < rb; ++r) local_row[row_[row_start_[b] + r]] = r;
    phi_offset_[b + 1] = phi_offset_[b] + nb * nb;
    w_offset_[b + 1] = w_offset_[b] + nb * rb;
    for (int c = 0; c < nb; ++c) {
      const int j = var_[block_start_[b] + c];
      for (int e = kp[j]; e < kp[j + 1]; ++e) {
        const int i = ki[e];
        if (i < n) {
          if (local[i] >= c) {  // Φ's lower triangle
            phi_src_.push_back(e);
            phi_dst_.push_back(phi_offset_[b] + local[i] + c * nb);
          }
        } else {
          w_src_.push_back(e);
          w_dst_.push_back(w_offset_[b] + local_row[i - n] + c * rb);
        }
      }
    }
  }
  e_src_.resize(q_);
  for (int i = 0; i < q_; ++i) e_src_[i] = Find(kp, ki, n + i, n + i);

  // Y's pattern (both triangles), AMD's order of it, then Y permuted, upper triangle.
  std::vector<Triplet> triplets;
  for (int i = 0; i < q_; ++i) triplets.emplace_back(i, i, 1.0);
  for (int b = 0; b < blocks; ++b) {
    for (int r1 = row_start_[b]; r1 < row_start_[b + 1]; ++r1) {
      for (int r2 = row_start_[b]; r2 < r1; ++r2) {
        triplets.emplace_back(row_[r1], row_[r2], 1.0);
        triplets.emplace_back(row_[r2], row_[r1], 1.0);
      }
    }
  }
  Pattern full(q_, q_);
  full.setFromTriplets(triplets.begin(), triplets.end());
  full.makeCompressed();
  std::vector<int> perm(q_);
  pinv_.assign(q_, 0);
  std::vector<int>& pinv = pinv_;
  double control[AMD_CONTROL];
  double info[AMD_INFO];
  amd_defaults(control);
  if (q_ > 0 && amd_order(q_, full.outerIndexPtr(), full.innerIndexPtr(), perm.data(), control,
                          info) != AMD_OK) {
    return false;
  }
  for (int k = 0; k < q_; ++k) pinv[perm[k]] = k;
  row_perm_.resize(row_.size());
  for (std::size_t k = 0; k < row_.size(); ++k) row_perm_[k] = pinv[row_[k]];
  triplets.clear();
  for (int i = 0; i < q_; ++i) triplets.emplace_back(i, i, 1.0);
  for (int b = 0; b < blocks; ++b) {
    for (int r1 = row_start_[b]; r1 < row_start_[b + 1]; ++r1) {
      for (int r2 = row_start_[b]; r2 < r1; ++r2) {
        const int a = row_perm_[r1], c = row_perm_[r2];
        triplets.emplace_back(std::min(a, c), std::max(a, c), 1.0);
      }
    }
  }
  Pattern upper(q_, q_);
  upper.setFromTriplets(triplets.begin(), triplets.end());
  upper.makeCompressed();
  yp_.assign(upper.outerIndexPtr(), upper.outerIndexPtr() + q_ + 1);
  yi_.assign(upper.innerIndexPtr(), upper.innerIndexPtr() + upper.nonZeros());
  yx_.assign(std::max<std::size_t>(yi_.size(), 1), 0.0);
  y_pos_.clear();
  y_pos_start_.assign(blocks + 1, 0);
  int largest_rows = 0;
  for (int b = 0; b < blocks; ++b) {
    for (int r2 = row_start_[b]; r2 < row_start_[b + 1]; ++r2) {
      for (int r1 = r2; r1 < row_start_[b + 1]; ++r1) {
        const int a = row_perm_[r1], c = row_perm_[r2];
        y_pos_.push_back(Find(yp_, yi_, std::min(a, c), std::max(a, c)));
      }
    }
    y_pos_start_[b + 1] = static_cast<int>(y_pos_.size());
    largest_rows = std::max(largest_rows, row_start_[b + 1] - row_start_[b]);
  }
  gram_.assign(std::max(largest_rows * largest_rows, 1), 0.0);
  t_.assign(std::max(largest_rows, 1), 0.0);
  y_diag_.resize(q_);
  for (int i = 0; i < q_; ++i) y_diag_[i] = Find(yp_, yi_, pinv[i], pinv[i]);

  lp_.assign(q_ + 1, 0);
  parent_.assign(std::max(q_, 1), 0);
  lnz_.assign(std::max(q_, 1), 0);
  flag_.assign(std::max(q_, 1), 0);
  pattern_.assign(std::max(q_, 1), 0);
  ldl_symbolic(q_, yp_.data(), yi_.data(), lp_.data(), parent_.data(), lnz_.data(), flag_.data(),
               nullptr, nullptr);
  li_.assign(std::max(lp_[q_], 1), 0);
  lx_.assign(std::max(lp_[q_], 1), 0.0);
  d_.assign(std::max(q_, 1), 0.0);
  work_.assign(std::max(q_, 1), 0.0);
  phi_.assign(std::max(phi_offset_[blocks], 1), 0.0);
  w_.assign(std::max(w_offset_[blocks], 1), 0.0);
  s_.assign(std::max(n, 1), 0.0);
  ry_.assign(std::max(q_, 1), 0.0);
  return true;
}

bool NormalEquations::Factor(const std::vector<double>& kx) {
  std::fill(phi_.begin(), phi_.end(), 0.0);
  for (std::size_t k = 0; k < phi_src_.size(); ++k) phi_[phi_dst_[k]] = kx[phi_src_[k]];
  std::fill(w_.begin(), w_.end(), 0.0);
  for (std::size_t k = 0; k < w_src_.size(); ++k) w_[w_dst_[k]] = kx[w_src_[k]];
  std::fill(yx_.begin(), yx_.end(), 0.0);
  for (int i = 0; i < q_; ++i) yx_[y_diag_[i]] = -kx[e_src_[i]];  // E = −K's lower-right
  const int blocks = this->blocks();
  for (int b = 0; b < blocks; ++b) {
    const int nb = block_start_[b + 1] - block_start_[b];
    const int rb = row_start_[b + 1] - row_start_[b];
    double* const l = phi_.data() + phi_offset_[b];
    if (!DenseCholesky(nb, l)) return false;
    // W_b' = Ã_b·L_b'⁻¹ (rb×nb, column c over the block's rows): column by column.
    double* const wt = w_.data() + w_offset_[b];
    for (int c = 0; c < nb; ++c) {
      const double* const lc = l + c * nb;
      double* const wc = wt + c * rb;
      const double inverse = 1.0 / lc[c];
      for (int r = 0; r < rb; ++r) wc[r] *= inverse;
      for (int i = c + 1; i < nb; ++i) {
        if (lc[i] != 0.0) SubtractScaled(rb, lc[i], wc, wt + i * rb);
      }
    }
    // The block's part of Y, W_b'·W_b = Σ_c (column c)(column c)' (lower triangle), then
    // added at its places in Y (y_pos_'s order: column by column).
    double* const gram = gram_.data();
    std::fill(gram, gram + rb * rb, 0.0);
    for (int c = 0; c < nb; ++c) {
      const double* const wc = wt + c * rb;
      for (int r2 = 0; r2 < rb; ++r2) {
        // a row of Ã_b with one entry (x_k's own dynamics row, −x_k) is zero in W_b' before
        // that entry's column: skip its zeros
        if (wc[r2] != 0.0) SubtractScaled(rb - r2, -wc[r2], wc + r2, gram + r2 * rb + r2);
      }
    }
    const int* pos = y_pos_.data() + y_pos_start_[b];
    for (int r2 = 0; r2 < rb; ++r2) {
      for (int r1 = r2; r1 < rb; ++r1) yx_[*pos++] += gram[r1 + r2 * rb];
    }
  }
  const int done = ldl_numeric(q_, yp_.data(), yi_.data(), yx_.data(), lp_.data(), parent_.data(),
                               lnz_.data(), li_.data(), lx_.data(), d_.data(), work_.data(),
                               pattern_.data(), flag_.data(), nullptr, nullptr);
  if (done != q_) return false;
  for (int k = 0; k < q_; ++k) {
    if (!(d_[k] > 0.0) || !std::isfinite(d_[k])) return false;  // Y is SPD
  }
  return true;
}

void NormalEquations::Solve(const double* rhs, double* x) {
  // s_b = L_b⁻¹·r_b, and Y's right side Ã·Φ⁻¹·r − t = Σ_b W_b'·s_b − t (in Y's order).
  std::fill(ry_.begin(), ry_.end(), 0.0);
  const int blocks = this->blocks();
  double* const t = t_.data();
  for (int b = 0; b < blocks; ++b) {
    const int v0 = block_start_[b], nb = block_start_[b + 1] - v0;
    const int rb = row_start_[b + 1] - row_start_[b];
    const double* const l = phi_.data() + phi_offset_[b];
    const double* const wt = w_.data() + w_offset_[b];
    const int* const rows = row_perm_.data() + row_start_[b];
    double* const s = s_.data() + v0;
    for (int c = 0; c < nb; ++c) s[c] = rhs[var_[v0 + c]];
    ForwardSolve(nb, l, s);
    std::fill(t, t + rb, 0.0);
    for (int c = 0; c < nb; ++c) SubtractScaled(rb, -s[c], wt + c * rb, t);
    for (int r = 0; r < rb; ++r) ry_[rows[r]] += t[r];
  }
  for (int i = 0; i < q_; ++i) ry_[pinv_[i]] -= rhs[n_ + i];
  ldl_lsolve(q_, ry_.data(), lp_.data(), li_.data(), lx_.data());
  ldl_dsolve(q_, ry_.data(), d_.data());
  ldl_ltsolve(q_, ry_.data(), lp_.data(), li_.data(), lx_.data());
  for (int i = 0; i < q_; ++i) x[n_ + i] = ry_[pinv_[i]];
  // x_b = L_b'⁻¹·(s_b − W_b·w_b).
  for (int b = 0; b < blocks; ++b) {
    const int v0 = block_start_[b], nb = block_start_[b + 1] - v0;
    const int rb = row_start_[b + 1] - row_start_[b];
    const double* const l = phi_.data() + phi_offset_[b];
    const double* const wt = w_.data() + w_offset_[b];
    const int* const rows = row_perm_.data() + row_start_[b];
    double* const s = s_.data() + v0;
    for (int r = 0; r < rb; ++r) t[r] = ry_[rows[r]];
    for (int c = 0; c < nb; ++c) {
      const double* const wc = wt + c * rb;
      double sum = 0.0;
      for (int r = 0; r < rb; ++r) sum += wc[r] * t[r];
      s[c] -= sum;
    }
    BackwardSolve(nb, l, s);
    for (int c = 0; c < nb; ++c) x[var_[v0 + c]] = s[c];
  }
}

}  // namespace icestab::qp_detail
