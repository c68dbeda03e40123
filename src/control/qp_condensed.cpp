// SPDX-License-Identifier: GPL-3.0-or-later
#include "qp_condensed.hpp"

#include <algorithm>
#include <cmath>

extern "C" {
#include <amd.h>
#include <ldl.h>
}

namespace icestab::qp_detail {

bool CondensedHessian::Analyze(int n, int nk, const std::vector<int>& kp,
                               const std::vector<int>& ki) {
  n_ = n;
  q_ = nk - n;
  // C_b's rows from K's first n columns (rows ≥ n), Φ's lower triangle (rows ≥ j, < n).
  std::vector<std::vector<int>> row_entries(q_);  // K positions of row r's entries
  std::vector<std::vector<int>> row_columns(q_);
  std::vector<int> phi_row, phi_col;
  phi_src_.clear();
  for (int j = 0; j < n; ++j) {
    for (int e = kp[j]; e < kp[j + 1]; ++e) {
      const int i = ki[e];
      if (i >= n) {
        row_entries[i - n].push_back(e);
        row_columns[i - n].push_back(j);
      } else if (i >= j) {
        phi_src_.push_back(e);
        phi_row.push_back(i);
        phi_col.push_back(j);
      }
    }
  }
  e_src_.assign(q_, -1);
  for (int r = 0; r < q_; ++r) {
    const int col = n + r;
    for (int e = kp[col]; e < kp[col + 1]; ++e) {
      if (ki[e] == col) e_src_[r] = e;
    }
    if (e_src_[r] < 0) return false;
  }
  // M's pattern (both triangles, as AMD wants): Φ's and every pair of entries of each row.
  std::vector<std::vector<int>> rows_of_column(n);
  const auto add = [&](int i, int j) {
    rows_of_column[j].push_back(i);
    if (i != j) rows_of_column[i].push_back(j);
  };
  for (std::size_t k = 0; k < phi_src_.size(); ++k) add(phi_row[k], phi_col[k]);
  for (int r = 0; r < q_; ++r) {
    const std::vector<int>& c = row_columns[r];
    for (std::size_t a = 0; a < c.size(); ++a) {
      for (std::size_t b = a; b < c.size(); ++b) add(c[b], c[a]);
    }
  }
  for (int j = 0; j < n; ++j) rows_of_column[j].push_back(j);  // the whole diagonal
  std::vector<int> full_p(n + 1, 0), full_i;
  for (int j = 0; j < n; ++j) {
    std::vector<int>& rows = rows_of_column[j];
    std::sort(rows.begin(), rows.end());
    rows.erase(std::unique(rows.begin(), rows.end()), rows.end());
    full_p[j + 1] = full_p[j] + static_cast<int>(rows.size());
    full_i.insert(full_i.end(), rows.begin(), rows.end());
  }
  perm_.assign(n, 0);
  std::vector<int> pinv(n);
  double control[AMD_CONTROL];
  double info[AMD_INFO];
  amd_defaults(control);
  if (amd_order(n, full_p.data(), full_i.data(), perm_.data(), control, info) != AMD_OK) {
    return false;
  }
  for (int k = 0; k < n; ++k) pinv[perm_[k]] = k;
  // M stored permuted: entry (i, j) is entry (pinv[i], pinv[j]) of P·M·P', upper triangle, so
  // that LDL needs no permutation of its own.
  std::vector<std::vector<int>> permuted(n);
  for (int j = 0; j < n; ++j) {
    for (int i : rows_of_column[j]) {
      const int pi = pinv[i], pj = pinv[j];
      if (pi <= pj) permuted[pj].push_back(pi);
    }
  }
  mp_.assign(n + 1, 0);
  mi_.clear();
  for (int j = 0; j < n; ++j) {
    std::sort(permuted[j].begin(), permuted[j].end());
    mp_[j + 1] = mp_[j] + static_cast<int>(permuted[j].size());
    mi_.insert(mi_.end(), permuted[j].begin(), permuted[j].end());
  }
  mx_.assign(mi_.size(), 0.0);
  // Where entry (i, j) of M (original indices) is stored.
  const auto position = [&](int i, int j) {
    int pi = pinv[i], pj = pinv[j];
    if (pi > pj) std::swap(pi, pj);
    const auto first = mi_.begin() + mp_[pj], last = mi_.begin() + mp_[pj + 1];
    return static_cast<int>(std::lower_bound(first, last, pi) - mi_.begin());
  };
  phi_dst_.resize(phi_src_.size());
  for (std::size_t k = 0; k < phi_src_.size(); ++k) phi_dst_[k] = position(phi_row[k], phi_col[k]);
  row_start_.assign(1, 0);
  pair_start_.assign(1, 0);
  row_src_.clear();
  row_col_.clear();
  pair_dst_.clear();
  for (int r = 0; r < q_; ++r) {
    const std::vector<int>& c = row_columns[r];
    for (std::size_t a = 0; a < c.size(); ++a) {
      row_src_.push_back(row_entries[r][a]);
      row_col_.push_back(c[a]);
      for (std::size_t b = a; b < c.size(); ++b) pair_dst_.push_back(position(c[b], c[a]));
    }
    row_start_.push_back(static_cast<int>(row_src_.size()));
    pair_start_.push_back(static_cast<int>(pair_dst_.size()));
  }
  w_.assign(q_, 0.0);
  row_value_.assign(row_src_.size(), 0.0);
  lp_.assign(n + 1, 0);
  parent_.assign(n, 0);
  lnz_.assign(n, 0);
  flag_.assign(n, 0);
  pattern_.assign(n, 0);
  ldl_symbolic(n, mp_.data(), mi_.data(), lp_.data(), parent_.data(), lnz_.data(), flag_.data(),
               nullptr, nullptr);
  li_.assign(std::max(lp_[n], 1), 0);
  lx_.assign(std::max(lp_[n], 1), 0.0);
  diag_.assign(n, 0.0);
  work_.assign(n, 0.0);
  b_.assign(n, 0.0);
  return true;
}

bool CondensedHessian::Factor(const std::vector<double>& kx, double w_max) {
  double* const mx = mx_.data();
  std::fill(mx_.begin(), mx_.end(), 0.0);
  for (std::size_t k = 0; k < phi_src_.size(); ++k) mx[phi_dst_[k]] += kx[phi_src_[k]];
  const double e_min = 1.0 / w_max;
  for (int r = 0; r < q_; ++r) {
    const double e = -kx[e_src_[r]];
    if (!(e > 0.0)) return false;  // K's lower-right block must be negative
    const double w = 1.0 / std::max(e, e_min);
    w_[r] = w;
    const int first = row_start_[r], count = row_start_[r + 1] - first;
    double* const c = row_value_.data() + first;
    for (int a = 0; a < count; ++a) c[a] = kx[row_src_[first + a]];
    int at = pair_start_[r];
    for (int a = 0; a < count; ++a) {
      const double wa = w * c[a];
      for (int b = a; b < count; ++b) mx[pair_dst_[at++]] += wa * c[b];
    }
  }
  const int done = ldl_numeric(n_, mp_.data(), mi_.data(), mx, lp_.data(), parent_.data(),
                               lnz_.data(), li_.data(), lx_.data(), diag_.data(), work_.data(),
                               pattern_.data(), flag_.data(), nullptr, nullptr);
  if (done != n_) return false;
  for (int k = 0; k < n_; ++k) {  // M is positive definite
    if (!(diag_[k] > 0.0) || !std::isfinite(diag_[k])) return false;
  }
  return true;
}

void CondensedHessian::Solve(const double* rhs, double* x) {
  // b = r + C_b'·W·t, then M·x = b in M's (AMD's) order.
  double* const b = b_.data();
  std::copy(rhs, rhs + n_, b);
  for (int r = 0; r < q_; ++r) {
    const double wt = w_[r] * rhs[n_ + r];
    for (int e = row_start_[r]; e < row_start_[r + 1]; ++e) b[row_col_[e]] += wt * row_value_[e];
  }
  double* const work = work_.data();
  for (int k = 0; k < n_; ++k) work[k] = b[perm_[k]];
  ldl_lsolve(n_, work, lp_.data(), li_.data(), lx_.data());
  ldl_dsolve(n_, work, diag_.data());
  ldl_ltsolve(n_, work, lp_.data(), li_.data(), lx_.data());
  for (int k = 0; k < n_; ++k) x[perm_[k]] = work[k];
  // y = W·(C_b·x − t)
  for (int r = 0; r < q_; ++r) {
    double cx = 0.0;
    for (int e = row_start_[r]; e < row_start_[r + 1]; ++e) cx += row_value_[e] * x[row_col_[e]];
    x[n_ + r] = w_[r] * (cx - rhs[n_ + r]);
  }
}

}  // namespace icestab::qp_detail
