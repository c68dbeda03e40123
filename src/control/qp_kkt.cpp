// SPDX-License-Identifier: GPL-3.0-or-later
#include "qp_kkt.hpp"

#include <Eigen/SparseCore>
#include <algorithm>
#include <cmath>
#include <limits>

extern "C" {
#include <amd.h>
#include <ldl.h>
}

namespace icestab::qp_detail {
namespace {

using Triplet = Eigen::Triplet<double, int>;

// Componentwise backward error at which refinement stops: ~500 roundings, well below what
// the interior-point directions need (their errors are absorbed by the next iteration).
constexpr double kRoundingLevel = 1e-13;

// Position of entry (row, col) in the CSC arrays (sorted row indices); the pattern holds it.
int Find(const std::vector<int>& kp, const std::vector<int>& ki, int row, int col) {
  const auto first = ki.begin() + kp[col];
  const auto last = ki.begin() + kp[col + 1];
  return static_cast<int>(std::lower_bound(first, last, row) - ki.begin());
}

// Calls f(row in K, column in K) for every stored entry of H, A and the bounded rows of C, in
// their storage order, the blocks at their places in the lower-left of K.
template <typename F>
void ForEachBlockEntry(const QpProblem& pr, const std::vector<int>& kkt_row, F f) {
  const int n = static_cast<int>(pr.H.cols());
  for (int j = 0; j < n; ++j) {
    for (QpSparseMatrix::InnerIterator it(pr.H, j); it; ++it) f('H', static_cast<int>(it.row()), j);
  }
  for (int j = 0; j < n; ++j) {
    for (QpSparseMatrix::InnerIterator it(pr.A, j); it; ++it) {
      f('A', n + static_cast<int>(it.row()), j);
    }
  }
  for (int j = 0; j < n; ++j) {
    for (QpSparseMatrix::InnerIterator it(pr.C, j); it; ++it) f('C', kkt_row[it.row()], j);
  }
}

}  // namespace

bool KktSystem::Analyze(const QpProblem& pr, const std::vector<char>& bounded, QpKktForm form) {
  n_ = static_cast<int>(pr.H.cols());
  p_ = static_cast<int>(pr.A.rows());
  const int m = static_cast<int>(bounded.size());
  // Bounded rows of C with a single stored entry (simple bounds c·z_j) go into z_j's
  // diagonal; the other bounded rows get a row of K.
  std::vector<int> row_count(m, 0), row_entry(m, -1), entry_column(pr.C.nonZeros());
  for (int j = 0; j < n_; ++j) {
    for (int e = pr.C.outerIndexPtr()[j]; e < pr.C.outerIndexPtr()[j + 1]; ++e) {
      const int i = pr.C.innerIndexPtr()[e];
      ++row_count[i];
      row_entry[i] = e;
      entry_column[e] = j;
    }
  }
  kkt_row_.assign(m, -1);
  simple_row_.clear();
  simple_entry_.clear();
  simple_column_.clear();
  nk_ = n_ + p_;
  for (int i = 0; i < m; ++i) {
    if (!bounded[i]) continue;
    if (row_count[i] == 1) {
      simple_row_.push_back(i);
      simple_entry_.push_back(row_entry[i]);
      simple_column_.push_back(entry_column[row_entry[i]]);
    } else {
      kkt_row_[i] = nk_++;
    }
  }
  simple_value_.assign(simple_row_.size(), 0.0);
  std::vector<Triplet> triplets;
  for (int i = 0; i < nk_; ++i) triplets.emplace_back(i, i, 1.0);
  ForEachBlockEntry(pr, kkt_row_, [&](char, int i, int j) {
    if (i < 0) return;
    triplets.emplace_back(i, j, 1.0);
    triplets.emplace_back(j, i, 1.0);
  });
  QpSparseMatrix k(nk_, nk_);
  k.setFromTriplets(triplets.begin(), triplets.end());
  k.makeCompressed();
  kp_.assign(k.outerIndexPtr(), k.outerIndexPtr() + nk_ + 1);
  ki_.assign(k.innerIndexPtr(), k.innerIndexPtr() + k.nonZeros());
  kx_.assign(ki_.size(), 0.0);
  kbase_.assign(ki_.size(), 0.0);
  for (auto* v : {&h_pos_, &h_mirror_pos_, &a_pos_, &a_mirror_pos_, &c_pos_, &c_mirror_pos_}) {
    v->clear();
  }
  ForEachBlockEntry(pr, kkt_row_, [&](char block, int i, int j) {
    const int pos = i < 0 ? -1 : Find(kp_, ki_, i, j);
    const int mirror = i < 0 || i == j ? -1 : Find(kp_, ki_, j, i);
    auto& positions = block == 'H' ? h_pos_ : block == 'A' ? a_pos_ : c_pos_;
    auto& mirrors = block == 'H' ? h_mirror_pos_ : block == 'A' ? a_mirror_pos_ : c_mirror_pos_;
    positions.push_back(pos);
    mirrors.push_back(mirror);
  });
  diag_pos_.resize(nk_);
  for (int i = 0; i < nk_; ++i) diag_pos_[i] = Find(kp_, ki_, i, i);
  for (Eigen::VectorXd* v : {&d_inverse_, &rhs_, &x_, &residual_, &scale_, &correction_})
    v->setZero(nk_);

  form_ = QpKktForm::kAugmented;
  if (form == QpKktForm::kCondensed && p_ == 0 && condensed_.Analyze(n_, nk_, kp_, ki_)) {
    form_ = QpKktForm::kCondensed;
    return true;
  }
  if (form == QpKktForm::kNormalEquations &&
      normal_.Analyze(n_, nk_, kp_, ki_, kMaxNormalEquationsBlock)) {
    form_ = QpKktForm::kNormalEquations;
    return true;
  }
  perm_.assign(nk_, 0);
  perm_inv_.assign(nk_, 0);
  double control[AMD_CONTROL];
  double info[AMD_INFO];
  amd_defaults(control);
  if (amd_order(nk_, kp_.data(), ki_.data(), perm_.data(), control, info) != AMD_OK) return false;
  lp_.assign(nk_ + 1, 0);
  parent_.assign(nk_, 0);
  lnz_.assign(nk_, 0);
  flag_.assign(nk_, 0);
  pattern_.assign(nk_, 0);
  ldl_symbolic(nk_, kp_.data(), ki_.data(), lp_.data(), parent_.data(), lnz_.data(), flag_.data(),
               perm_.data(), perm_inv_.data());
  li_.assign(std::max(lp_[nk_], 1), 0);
  lx_.assign(std::max(lp_[nk_], 1), 0.0);
  diag_.assign(nk_, 0.0);
  work_.assign(nk_, 0.0);
  return true;
}

void KktSystem::LoadValues(const QpProblem& pr) {
  std::fill(kbase_.begin(), kbase_.end(), 0.0);
  const auto load = [&](const std::vector<int>& pos, const std::vector<int>& mirror,
                        const double* values) {
    for (std::size_t e = 0; e < pos.size(); ++e) {
      if (pos[e] >= 0) kbase_[pos[e]] += values[e];
      if (mirror[e] >= 0) kbase_[mirror[e]] += values[e];
    }
  };
  load(h_pos_, h_mirror_pos_, pr.H.valuePtr());
  load(a_pos_, a_mirror_pos_, pr.A.valuePtr());
  load(c_pos_, c_mirror_pos_, pr.C.valuePtr());
  for (std::size_t k = 0; k < simple_row_.size(); ++k) {
    simple_value_[k] = pr.C.valuePtr()[simple_entry_[k]];
  }
  if (form_ == QpKktForm::kCondensed) {
    double h_scale = 1.0;
    for (int i = 0; i < n_; ++i) h_scale = std::max(h_scale, std::abs(kbase_[diag_pos_[i]]));
    weight_cap_ = weight_cap_relative_ * h_scale;
  }
}

bool KktSystem::Factor(const Eigen::VectorXd& d) {
  std::copy(kbase_.begin(), kbase_.end(), kx_.begin());
  d_inverse_.setZero();
  for (std::size_t i = 0; i < kkt_row_.size(); ++i) {
    if (kkt_row_[i] >= 0) d_inverse_[kkt_row_[i]] = 1.0 / d[static_cast<Eigen::Index>(i)];
  }
  for (int i = 0; i < nk_; ++i) {
    kx_[diag_pos_[i]] += i < n_ ? delta_primal_ : -delta_dual_ - d_inverse_[i];
  }
  // Simple bounds condensed: d·c² on their variable's diagonal.
  for (std::size_t k = 0; k < simple_row_.size(); ++k) {
    const double c = simple_value_[k];
    kx_[diag_pos_[simple_column_[k]]] += d[simple_row_[k]] * c * c;
  }
  ++numeric_count_;
  if (form_ == QpKktForm::kNormalEquations) return normal_.Factor(kx_);
  if (form_ == QpKktForm::kCondensed) return condensed_.Factor(kx_, weight_cap_);
  const int done = ldl_numeric(nk_, kp_.data(), ki_.data(), kx_.data(), lp_.data(), parent_.data(),
                               lnz_.data(), li_.data(), lx_.data(), diag_.data(), work_.data(),
                               pattern_.data(), flag_.data(), perm_.data(), perm_inv_.data());
  if (done != nk_) return false;
  // Quasi-definite: the pivots of z are positive, the others negative, whatever the order.
  for (int k = 0; k < nk_; ++k) {
    const bool primal = perm_[k] < n_;
    if (!std::isfinite(diag_[k]) || (primal ? diag_[k] <= 0.0 : diag_[k] >= 0.0)) return false;
  }
  return true;
}

void KktSystem::SolveWithFactor(const double* rhs, double* x) {
  if (form_ == QpKktForm::kNormalEquations) {
    normal_.Solve(rhs, x);
    return;
  }
  if (form_ == QpKktForm::kCondensed) {
    condensed_.Solve(rhs, x);
    return;
  }
  ldl_perm(nk_, work_.data(), const_cast<double*>(rhs), perm_.data());
  ldl_lsolve(nk_, work_.data(), lp_.data(), li_.data(), lx_.data());
  ldl_dsolve(nk_, work_.data(), diag_.data());
  ldl_ltsolve(nk_, work_.data(), lp_.data(), li_.data(), lx_.data());
  ldl_permt(nk_, x, work_.data(), perm_.data());
}

// residual = rhs − K(d)·x with δ = 0; returns the componentwise backward error
// max_i |residual_i| / (|K|·|x| + |rhs|)_i, the measure LAPACK's refinement uses (it does not
// let the large entries of inactive bound rows hide errors elsewhere).
double KktSystem::Residual(const Eigen::VectorXd& x) {
  const int* const kp = kp_.data();
  const int* const ki = ki_.data();
  const double* const kx = kx_.data();
  const double* const xv = x.data();
  const double* const rhs = rhs_.data();
  double* const residual = residual_.data();
  double* const scale = scale_.data();
  for (int i = 0; i < nk_; ++i) {
    residual[i] = rhs[i];
    scale[i] = std::abs(rhs[i]);
  }
  // K is symmetric and stored whole with sorted rows: column j's entries below the diagonal
  // follow its diagonal entry. Each such entry K_ij serves row i (· x_j) and row j (· x_i).
  const int* const diag = diag_pos_.data();
  for (int j = 0; j < nk_; ++j) {
    const double xj = xv[j];
    const double on_diagonal = kx[diag[j]] * xj;
    double row_j = on_diagonal, scale_j = std::abs(on_diagonal);
    const int end = kp[j + 1];
    for (int e = diag[j] + 1; e < end; ++e) {
      const int i = ki[e];
      const double below = kx[e] * xj;
      residual[i] -= below;
      scale[i] += std::abs(below);
      const double mirror = kx[e] * xv[i];
      row_j += mirror;
      scale_j += std::abs(mirror);
    }
    residual[j] -= row_j;
    scale[j] += scale_j;
  }
  for (int i = 0; i < n_; ++i) residual[i] += delta_primal_ * xv[i];
  for (int i = n_; i < nk_; ++i) residual[i] -= delta_dual_ * xv[i];
  double error = 0.0;
  for (int i = 0; i < nk_; ++i) {
    if (scale[i] > 0.0) error = std::max(error, std::abs(residual[i]) / scale[i]);
  }
  return error;
}

void KktSystem::Solve(const Eigen::VectorXd& f, const Eigen::VectorXd& e, const Eigen::VectorXd& q,
                      int max_refinement, Eigen::VectorXd* dz, Eigen::VectorXd* dy) {
  // The last block of K·(dz, dy, v) = (f, e, r) reads C_b·dz − v/d = r, so v = d·(C_b·dz − r)
  // and the first block becomes (H + C_b'dC_b)·dz + A'dy = f + C_b'·(d·r): r = −q/d.
  // A simple bound row c·z_j is condensed: its part of f − C'q, −c·q, goes into row j.
  rhs_.head(n_) = f;
  rhs_.segment(n_, p_) = e;
  for (std::size_t i = 0; i < kkt_row_.size(); ++i) {
    if (kkt_row_[i] >= 0)
      rhs_[kkt_row_[i]] = -q[static_cast<Eigen::Index>(i)] * d_inverse_[kkt_row_[i]];
  }
  for (std::size_t k = 0; k < simple_row_.size(); ++k) {
    rhs_[simple_column_[k]] -= simple_value_[k] * q[simple_row_[k]];
  }
  SolveWithFactor(rhs_.data(), x_.data());
  double last = INFINITY;
  for (int step = 0; step <= max_refinement; ++step) {
    const double error = Residual(x_);
    if (error > last) {  // the last correction did harm (ill-conditioned K): take it back
      x_ -= correction_;
      break;
    }
    // Stop at rounding level, when refinement no longer halves the error, or at the limit.
    if (error <= kRoundingLevel || error > 0.5 * last || step == max_refinement) break;
    last = error;
    SolveWithFactor(residual_.data(), correction_.data());
    x_ += correction_;
  }
  *dz = x_.head(n_);
  *dy = x_.segment(n_, p_);
}

}  // namespace icestab::qp_detail
