// SPDX-License-Identifier: GPL-3.0-or-later
// The linear MPC problem as a sparse QP (include/icestab/control/qp.hpp, docs/qp.md).
#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

#include "icestab/control/qp.hpp"

namespace icestab {
namespace {

using Eigen::MatrixXd;
using Eigen::VectorXd;
using Triplet = Eigen::Triplet<double, int>;

bool Symmetric(const MatrixXd& x) {
  return (x - x.transpose()).cwiseAbs().maxCoeff() <= 1e-12 * (1.0 + x.cwiseAbs().maxCoeff());
}

// Every entry of the upper triangle of 2·w at (offset, offset), zeros included, so that the
// pattern depends on the sizes only (an LTV sequence keeps one pattern).
void AddWeightBlock(const MatrixXd& w, int offset, std::vector<Triplet>* t) {
  for (int j = 0; j < w.cols(); ++j) {
    for (int i = 0; i <= j; ++i) t->emplace_back(offset + i, offset + j, 2.0 * w(i, j));
  }
}

// Every entry of −m at (row, col).
void AddNegatedBlock(const MatrixXd& m, int row, int col, std::vector<Triplet>* t) {
  for (int j = 0; j < m.cols(); ++j) {
    for (int i = 0; i < m.rows(); ++i) t->emplace_back(row + i, col + j, -m(i, j));
  }
}

QpSparseMatrix FromTriplets(int rows, int cols, const std::vector<Triplet>& t) {
  QpSparseMatrix m(rows, cols);
  m.setFromTriplets(t.begin(), t.end());
  m.makeCompressed();
  return m;
}

}  // namespace

std::string LinearMpcData::Validate() const {
  const auto nx = A.rows();
  const auto nu = B.cols();
  if (nx < 1 || A.cols() != nx || B.rows() != nx || nu < 1) return "A must be nx x nx, B nx x nu";
  if (Q.rows() != nx || Q.cols() != nx || P.rows() != nx || P.cols() != nx) {
    return "Q and P must be nx x nx";
  }
  if (R.rows() != nu || R.cols() != nu) return "R must be nu x nu";
  if (horizon < 1) return "horizon must be >= 1";
  for (const VectorXd* v : {&u_min, &u_max, &du_min, &du_max}) {
    if (v->size() != nu) return "u_min, u_max, du_min and du_max must have nu entries";
  }
  if (!A.allFinite() || !B.allFinite() || !Q.allFinite() || !R.allFinite() || !P.allFinite()) {
    return "A, B, Q, R and P must be finite";
  }
  if (!Symmetric(Q) || !Symmetric(R) || !Symmetric(P)) return "Q, R and P must be symmetric";
  if ((u_min.array() > u_max.array()).any() || (du_min.array() > du_max.array()).any()) {
    return "lower bounds must not exceed upper bounds";
  }
  if (S.size() != 0 && (S.rows() != nx || S.cols() != nu || !S.allFinite())) {
    return "S must be empty or a finite nx x nu matrix";
  }
  if (x_min.size() != x_max.size() || (x_min.size() != 0 && x_min.size() != nx)) {
    return "x_min and x_max must both be empty or have nx entries";
  }
  if (x_min.size() != 0 && (x_min.array() > x_max.array()).any()) {
    return "lower bounds must not exceed upper bounds";
  }
  return "";
}

namespace {

// Whether state i has bound rows (a finite side).
bool StateBounded(const LinearMpcData& d, int i) {
  return d.x_min.size() != 0 && (std::isfinite(d.x_min[i]) || std::isfinite(d.x_max[i]));
}

// What entry z[index] is: u_k (is_input) or x_k, and its offset in that vector.
struct MpcVariable {
  bool is_input;
  int k;
  int offset;
};
MpcVariable Classify(int index, int nx, int nu) {
  const int block = index / (nu + nx);
  const int o = index % (nu + nx);
  if (o < nu) return {true, block, o};
  return {false, block + 1, o - nu};
}

}  // namespace

QpProblem BuildLinearMpcQp(const LinearMpcData& data, const VectorXd& x0, const VectorXd& u_prev) {
  const std::string problem = data.Validate();
  if (!problem.empty()) throw std::invalid_argument("LinearMpcData: " + problem);
  const int nx = static_cast<int>(data.A.rows());
  const int nu = static_cast<int>(data.B.cols());
  const int np = data.horizon;
  const int n = np * (nu + nx);
  std::vector<Triplet> h, a, c;
  for (int k = 0; k < np; ++k) {
    AddWeightBlock(data.R, MpcInputIndex(k, nx, nu), &h);
    AddWeightBlock(k + 1 < np ? data.Q : data.P, MpcStateIndex(k + 1, nx, nu), &h);
    if (data.S.size() != 0 && k > 0) {  // 2·S between x_k and u_k (x_k comes first in z)
      for (int j = 0; j < nu; ++j) {
        for (int i = 0; i < nx; ++i) {
          h.emplace_back(MpcStateIndex(k, nx, nu) + i, MpcInputIndex(k, nx, nu) + j,
                         2.0 * data.S(i, j));
        }
      }
    }
    // dynamics row block k: x_{k+1} − A·x_k − B·u_k = 0 (A·x_0 moves to b)
    for (int i = 0; i < nx; ++i) a.emplace_back(k * nx + i, MpcStateIndex(k + 1, nx, nu) + i, 1.0);
    AddNegatedBlock(data.B, k * nx, MpcInputIndex(k, nx, nu), &a);
    if (k > 0) AddNegatedBlock(data.A, k * nx, MpcStateIndex(k, nx, nu), &a);
    // input rows k·nu…, rate rows (Np + k)·nu…: u_k and u_k − u_{k−1}
    for (int i = 0; i < nu; ++i) {
      c.emplace_back(k * nu + i, MpcInputIndex(k, nx, nu) + i, 1.0);
      c.emplace_back((np + k) * nu + i, MpcInputIndex(k, nx, nu) + i, 1.0);
      if (k > 0) c.emplace_back((np + k) * nu + i, MpcInputIndex(k - 1, nx, nu) + i, -1.0);
    }
  }
  // State bound rows after the input and rate rows: for k = 1…Np, the bounded states.
  int bounded = 0;
  for (int i = 0; i < nx; ++i) bounded += StateBounded(data, i) ? 1 : 0;
  const int m = 2 * np * nu + np * bounded;
  for (int k = 1, row = 2 * np * nu; k <= np; ++k) {
    for (int i = 0; i < nx; ++i) {
      if (StateBounded(data, i)) c.emplace_back(row++, MpcStateIndex(k, nx, nu) + i, 1.0);
    }
  }
  QpProblem qp;
  qp.H = FromTriplets(n, n, h);
  qp.g = VectorXd::Zero(n);
  qp.A = FromTriplets(np * nx, n, a);
  qp.b = VectorXd::Zero(np * nx);
  qp.C = FromTriplets(m, n, c);
  qp.l.resize(m);
  qp.u.resize(m);
  for (int k = 0; k < np; ++k) {
    qp.l.segment(k * nu, nu) = data.u_min;
    qp.u.segment(k * nu, nu) = data.u_max;
    qp.l.segment((np + k) * nu, nu) = data.du_min;
    qp.u.segment((np + k) * nu, nu) = data.du_max;
  }
  for (int k = 1, row = 2 * np * nu; k <= np; ++k) {
    for (int i = 0; i < nx; ++i) {
      if (!StateBounded(data, i)) continue;
      qp.l[row] = data.x_min[i];
      qp.u[row] = data.x_max[i];
      ++row;
    }
  }
  SetLinearMpcInitialState(data, x0, u_prev, &qp);
  return qp;
}

void SetLinearMpcInitialState(const LinearMpcData& data, const VectorXd& x0, const VectorXd& u_prev,
                              QpProblem* qp) {
  const auto nx = data.A.rows();
  const auto nu = data.B.cols();
  if (x0.size() != nx || u_prev.size() != nu) {
    throw std::invalid_argument("SetLinearMpcInitialState: x0 needs nx entries, u_prev nu");
  }
  qp->b.head(nx).noalias() = data.A * x0;
  const auto first_rate = static_cast<Eigen::Index>(data.horizon) * nu;
  qp->l.segment(first_rate, nu) = u_prev + data.du_min;
  qp->u.segment(first_rate, nu) = u_prev + data.du_max;
  if (data.S.size() != 0) qp->g.head(nu).noalias() = 2.0 * (data.S.transpose() * x0);
}

void UpdateLinearMpcMatrices(const LinearMpcData& data, QpProblem* qp) {
  const int nx = static_cast<int>(data.A.rows());
  const int nu = static_cast<int>(data.B.cols());
  const int np = data.horizon;
  const int n = np * (nu + nx);
  if (qp->H.rows() != n || qp->H.cols() != n || qp->A.rows() != np * nx || qp->A.cols() != n ||
      data.A.cols() != nx || data.B.rows() != nx || data.Q.rows() != nx || data.P.rows() != nx ||
      data.R.rows() != nu || (data.S.size() != 0 && (data.S.rows() != nx || data.S.cols() != nu))) {
    throw std::invalid_argument("UpdateLinearMpcMatrices: the data's sizes are not the problem's");
  }
  const bool cross = data.S.size() != 0;
  for (int j = 0; j < n; ++j) {
    const MpcVariable cj = Classify(j, nx, nu);
    for (QpSparseMatrix::InnerIterator it(qp->H, j); it; ++it) {
      const MpcVariable ci = Classify(static_cast<int>(it.row()), nx, nu);
      double v = 0.0;
      if (ci.is_input && cj.is_input && ci.k == cj.k) {
        v = 2.0 * data.R(ci.offset, cj.offset);
      } else if (!ci.is_input && !cj.is_input && ci.k == cj.k) {
        v = 2.0 * (ci.k < np ? data.Q(ci.offset, cj.offset) : data.P(ci.offset, cj.offset));
      } else if (cross && !ci.is_input && cj.is_input && ci.k == cj.k) {
        v = 2.0 * data.S(ci.offset, cj.offset);
      }
      it.valueRef() = v;
    }
    for (QpSparseMatrix::InnerIterator it(qp->A, j); it; ++it) {
      const int row = static_cast<int>(it.row());
      const int k = row / nx, ri = row % nx;  // x_{k+1} − A·x_k − B·u_k
      double v = 0.0;
      if (cj.is_input) {
        v = -data.B(ri, cj.offset);
      } else if (cj.k == k + 1) {
        v = ri == cj.offset ? 1.0 : 0.0;
      } else {
        v = -data.A(ri, cj.offset);
      }
      it.valueRef() = v;
    }
  }
}

CondensedMpcQp BuildCondensedMpcQp(const LinearMpcData& data, const VectorXd& x0,
                                   const VectorXd& u_prev, const MpcPattern* pattern) {
  if (std::string p = data.Validate(); !p.empty()) {
    throw std::invalid_argument("BuildCondensedMpcQp: " + p);
  }
  const int nx = static_cast<int>(data.A.rows());
  const int nu = static_cast<int>(data.B.cols());
  const int np = data.horizon;
  if (x0.size() != nx || u_prev.size() != nu) {
    throw std::invalid_argument("BuildCondensedMpcQp: x0 must have nx entries, u_prev nu");
  }
  const int n = np * nu;
  CondensedMpcQp c;
  c.nx = nx;
  c.nu = nu;
  c.horizon = np;
  c.has_cross_term = data.S.size() > 0;
  if (pattern != nullptr && (pattern->a.rows() != nx || pattern->a.cols() != nx ||
                             pattern->b.rows() != nx || pattern->b.cols() != nu)) {
    throw std::invalid_argument("BuildCondensedMpcQp: the pattern must be nx x nx and nx x nu");
  }
  c.a_pattern = pattern != nullptr ? pattern->a : MpcPattern::Mask(data.A.array() != 0.0);
  c.b_pattern = pattern != nullptr ? pattern->b : MpcPattern::Mask(data.B.array() != 0.0);
  // Structural pattern of A^m·B: boolean powers of A's and B's nonzeros.
  std::vector<MpcPattern::Mask> e_pattern(np);
  {
    const MatrixXd a = c.a_pattern.cast<double>();
    MatrixXd reach = c.b_pattern.cast<double>();
    for (int m = 0; m < np; ++m) {
      e_pattern[m] = reach.array() != 0.0;
      reach = a * reach;
    }
  }
  // Work arrays of the value update (sized once).
  c.power.assign(np + 1, MatrixXd::Zero(nx, nx));
  c.e.assign(np, MatrixXd::Zero(nx, nu));
  c.w.assign(np, MatrixXd::Zero(nx, nx));
  c.t.assign(np, MatrixXd::Zero(nx, nu));
  c.aw = MatrixXd::Zero(nx, nx);
  c.hessian = MatrixXd::Zero(n, n);
  c.g_x0 = MatrixXd::Zero(n, nx);
  // H: every entry of the upper triangle (dense); values below.
  std::vector<Triplet> t;
  for (int j = 0; j < n; ++j) {
    for (int i = 0; i <= j; ++i) t.emplace_back(i, j, 1.0);
  }
  QpProblem& qp = c.problem;
  qp.H = FromTriplets(n, n, t);
  qp.g = VectorXd::Zero(n);
  qp.A.resize(0, n);
  qp.A.makeCompressed();
  qp.b.resize(0);
  // C: the inputs, the rates (u_0 − u_prev: a simple row), then the bounded states (the
  // entries A^m·B may have; values below).
  t.clear();
  int row = 0;
  std::vector<double> lo, hi;
  for (int k = 0; k < np; ++k) {
    for (int i = 0; i < nu; ++i, ++row) {
      t.emplace_back(row, k * nu + i, 1.0);
      lo.push_back(data.u_min[i]);
      hi.push_back(data.u_max[i]);
    }
  }
  c.first_rate_row = row;
  for (int k = 0; k < np; ++k) {
    for (int i = 0; i < nu; ++i, ++row) {
      t.emplace_back(row, k * nu + i, 1.0);
      if (k > 0) t.emplace_back(row, (k - 1) * nu + i, -1.0);
      lo.push_back(data.du_min[i]);
      hi.push_back(data.du_max[i]);
    }
  }
  c.first_state_row = row;
  for (int k = 1; k <= np; ++k) {
    for (int s = 0; s < nx; ++s) {
      if (!StateBounded(data, s)) continue;
      for (int j = 0; j < k; ++j) {
        for (int i = 0; i < nu; ++i) {
          if (e_pattern[k - 1 - j](s, i)) t.emplace_back(row, j * nu + i, 1.0);
        }
      }
      c.state_row_index.push_back((k - 1) * nx + s);
      lo.push_back(data.x_min[s]);
      hi.push_back(data.x_max[s]);
      ++row;
    }
  }
  qp.C = FromTriplets(row, n, t);
  qp.l = Eigen::Map<VectorXd>(lo.data(), row);
  qp.u = Eigen::Map<VectorXd>(hi.data(), row);
  c.state_lower = qp.l.tail(row - c.first_state_row);
  c.state_upper = qp.u.tail(row - c.first_state_row);
  UpdateCondensedMpcMatrices(data, &c);
  SetCondensedMpcInitialState(data, x0, u_prev, &c);
  return c;
}

void UpdateCondensedMpcMatrices(const LinearMpcData& data, CondensedMpcQp* c) {
  const int nx = c->nx, nu = c->nu, np = c->horizon, n = np * nu;
  if (data.A.rows() != nx || data.A.cols() != nx || data.B.rows() != nx || data.B.cols() != nu ||
      data.horizon != np || (data.S.size() > 0) != c->has_cross_term) {
    throw std::invalid_argument("UpdateCondensedMpcMatrices: the sizes differ from the build's");
  }
  if (((data.A.array() != 0.0) && !c->a_pattern).any() ||
      ((data.B.array() != 0.0) && !c->b_pattern).any()) {
    throw std::invalid_argument(
        "UpdateCondensedMpcMatrices: A or B has a nonzero where the built problem had a zero");
  }
  // A^k and E_m = A^m·B: x_k = A^k x0 + Σ_{j<k} E_{k−1−j} u_j.
  c->power[0].setIdentity();
  for (int k = 1; k <= np; ++k) c->power[k].noalias() = data.A * c->power[k - 1];
  for (int m = 0; m < np; ++m) c->e[m].noalias() = c->power[m] * data.B;
  // The states' weights seen from step j: W_j = Σ_{m≥0} (A')^m Q_{j+1+m} A^m (Q_Np = P), by
  // the backward recursion W_{Np−1} = P, W_j = Q + A'·W_{j+1}·A; T_j = W_j·B.
  c->w[np - 1] = data.P;
  for (int j = np - 2; j >= 0; --j) {
    c->aw.noalias() = data.A.transpose() * c->w[j + 1];
    c->w[j].noalias() = c->aw * data.A;
    c->w[j] += data.Q;
  }
  for (int j = 0; j < np; ++j) c->t[j].noalias() = c->w[j] * data.B;
  // H's blocks i ≤ j: ∂²J/∂u_i∂u_j = 2·Σ_{k>j} E_{k−1−i}'Q_k E_{k−1−j} = 2·E_{j−i}'·T_j, plus
  // 2R (i = j) or the cross term 2·E_{j−1−i}'·S of 2·x_j'S·u_j (i < j).
  for (int j = 0; j < np; ++j) {
    for (int i = 0; i <= j; ++i) {
      auto block = c->hessian.block(i * nu, j * nu, nu, nu);
      block.noalias() = 2.0 * c->e[j - i].transpose() * c->t[j];
      if (i == j) {
        block += 2.0 * data.R;
      } else if (c->has_cross_term) {
        block.noalias() += 2.0 * c->e[j - 1 - i].transpose() * data.S;
      }
    }
  }
  // g = g_x0·x0: ∂J/∂u_i at z = 0 is 2·Σ_{k>i} E_{k−1−i}'Q_k A^k x0 + 2·S'A^i x0
  // = 2·(T_i'·A^{i+1} + S'·A^i)·x0.
  for (int i = 0; i < np; ++i) {
    c->g_x0.middleRows(i * nu, nu).noalias() = 2.0 * c->t[i].transpose() * c->power[i + 1];
    if (c->has_cross_term) {
      c->g_x0.middleRows(i * nu, nu).noalias() += 2.0 * data.S.transpose() * c->power[i];
    }
  }
  QpSparseMatrix& h = c->problem.H;
  for (int j = 0; j < n; ++j) {
    for (QpSparseMatrix::InnerIterator it(h, j); it; ++it) {
      const auto i = it.row();  // ≤ j: upper blocks, symmetrized within the diagonal ones
      it.valueRef() = i / nu == j / nu ? 0.5 * (c->hessian(i, j) + c->hessian(j, i))
                                       : c->hessian(i, j);
    }
  }
  // The state rows' entries: row of state s at step k, column of input i at step j.
  QpSparseMatrix& cm = c->problem.C;
  for (int col = 0; col < n; ++col) {
    const int j = col / nu, i = col % nu;
    for (QpSparseMatrix::InnerIterator it(cm, col); it; ++it) {
      const int r = static_cast<int>(it.row()) - c->first_state_row;
      if (r < 0) continue;
      const int index = c->state_row_index[static_cast<std::size_t>(r)];
      const int k = index / nx + 1, s = index % nx;
      it.valueRef() = c->e[k - 1 - j](s, i);
    }
  }
}

void SetCondensedMpcInitialState(const LinearMpcData& data, const VectorXd& x0,
                                 const VectorXd& u_prev, CondensedMpcQp* c) {
  QpProblem& qp = c->problem;
  qp.g.noalias() = c->g_x0 * x0;
  for (int i = 0; i < c->nu; ++i) {
    qp.l[c->first_rate_row + i] = data.du_min[i] + u_prev[i];
    qp.u[c->first_rate_row + i] = data.du_max[i] + u_prev[i];
  }
  for (std::size_t r = 0; r < c->state_row_index.size(); ++r) {
    const int index = c->state_row_index[r];  // state s of x_k: its free response A^k·x0
    const double f = c->power[index / c->nx + 1].row(index % c->nx).dot(x0);
    const auto row = static_cast<Eigen::Index>(c->first_state_row + r);
    qp.l[row] = c->state_lower[static_cast<Eigen::Index>(r)] - f;
    qp.u[row] = c->state_upper[static_cast<Eigen::Index>(r)] - f;
  }
}

}  // namespace icestab
