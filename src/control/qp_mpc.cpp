// SPDX-License-Identifier: GPL-3.0-or-later
// The linear MPC problem as a sparse QP (include/icestab/control/qp.hpp, docs/qp.md).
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
  return "";
}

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
  QpProblem qp;
  qp.H = FromTriplets(n, n, h);
  qp.g = VectorXd::Zero(n);
  qp.A = FromTriplets(np * nx, n, a);
  qp.b = VectorXd::Zero(np * nx);
  qp.C = FromTriplets(2 * np * nu, n, c);
  qp.l.resize(2 * np * nu);
  qp.u.resize(2 * np * nu);
  for (int k = 0; k < np; ++k) {
    qp.l.segment(k * nu, nu) = data.u_min;
    qp.u.segment(k * nu, nu) = data.u_max;
    qp.l.segment((np + k) * nu, nu) = data.du_min;
    qp.u.segment((np + k) * nu, nu) = data.du_max;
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
}

}  // namespace icestab
