// SPDX-License-Identifier: GPL-3.0-or-later
#include "icestab/control/qp.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "qp_kkt.hpp"

namespace icestab {
namespace {

using Eigen::VectorXd;

// y = H·x for H given by its upper triangle.
void MultiplySymmetricUpper(const QpSparseMatrix& h, const VectorXd& x, VectorXd* y) {
  y->setZero();
  for (int j = 0; j < h.cols(); ++j) {
    for (QpSparseMatrix::InnerIterator it(h, j); it; ++it) {
      const int i = static_cast<int>(it.row());
      (*y)[i] += it.value() * x[j];
      if (i != j) (*y)[j] += it.value() * x[i];
    }
  }
}

// y = M·x.
void Multiply(const QpSparseMatrix& m, const VectorXd& x, VectorXd* y) {
  y->setZero();
  for (int j = 0; j < m.cols(); ++j) {
    for (QpSparseMatrix::InnerIterator it(m, j); it; ++it) (*y)[it.row()] += it.value() * x[j];
  }
}

// y += M'·x.
void MultiplyTransposeAdd(const QpSparseMatrix& m, const VectorXd& x, VectorXd* y) {
  for (int j = 0; j < m.cols(); ++j) {
    double sum = 0.0;
    for (QpSparseMatrix::InnerIterator it(m, j); it; ++it) sum += it.value() * x[it.row()];
    (*y)[j] += sum;
  }
}

bool AllFinite(const double* v, Eigen::Index size) {
  for (Eigen::Index i = 0; i < size; ++i) {
    if (!std::isfinite(v[i])) return false;
  }
  return true;
}

// "" when the sizes of the data agree, else what is wrong.
std::string CheckSizes(const QpProblem& pr) {
  const auto n = pr.H.cols();
  if (pr.H.rows() != n) return "H must be square";
  if (pr.g.size() != n) return "g must have H's size";
  if (pr.A.cols() != n || pr.b.size() != pr.A.rows()) return "A must be p x n with b of size p";
  if (pr.C.cols() != n) return "C must have n columns";
  if (pr.l.size() != pr.C.rows() || pr.u.size() != pr.C.rows()) {
    return "l and u must have one entry per row of C";
  }
  if (!pr.H.isCompressed() || !pr.A.isCompressed() || !pr.C.isCompressed()) {
    return "H, A and C must be compressed (makeCompressed())";
  }
  return "";
}

// "" when the values are usable, else what is wrong (the first problem found).
std::string CheckValues(const QpProblem& pr) {
  for (int j = 0; j < pr.H.cols(); ++j) {
    for (QpSparseMatrix::InnerIterator it(pr.H, j); it; ++it) {
      if (it.row() > j) {
        return "H must hold only its upper triangle; entry (" + std::to_string(it.row()) + ", " +
               std::to_string(j) + ") is below the diagonal";
      }
    }
  }
  if (!AllFinite(pr.H.valuePtr(), pr.H.nonZeros())) return "H has a non-finite entry";
  if (!AllFinite(pr.A.valuePtr(), pr.A.nonZeros())) return "A has a non-finite entry";
  if (!AllFinite(pr.C.valuePtr(), pr.C.nonZeros())) return "C has a non-finite entry";
  if (!AllFinite(pr.g.data(), pr.g.size())) return "g has a non-finite entry";
  if (!AllFinite(pr.b.data(), pr.b.size())) return "b has a non-finite entry";
  for (Eigen::Index i = 0; i < pr.l.size(); ++i) {
    const std::string at = "[" + std::to_string(i) + "]";
    if (std::isnan(pr.l[i]) || std::isnan(pr.u[i])) return "l" + at + " or u" + at + " is NaN";
    if (pr.l[i] == INFINITY || pr.u[i] == -INFINITY)
      return "l" + at + " = +inf or u" + at + " = -inf";
    if (pr.l[i] > pr.u[i]) {
      return "l" + at + " = " + std::to_string(pr.l[i]) + " > u" + at + " = " +
             std::to_string(pr.u[i]);
    }
  }
  return "";
}

// "" when valid. Allocates only when something is wrong.
std::string CheckProblem(const QpProblem& pr) {
  std::string problem = CheckSizes(pr);
  if (problem.empty()) problem = CheckValues(pr);
  return problem;
}

bool SameArray(const std::vector<int>& stored, const int* v, Eigen::Index size) {
  return static_cast<Eigen::Index>(stored.size()) == size &&
         std::equal(stored.begin(), stored.end(), v);
}

// A copy of a matrix's pattern, to tell whether the next problem shares it.
struct PatternCopy {
  Eigen::Index rows = -1, cols = -1;
  std::vector<int> outer, inner;

  void Store(const QpSparseMatrix& m) {
    rows = m.rows();
    cols = m.cols();
    outer.assign(m.outerIndexPtr(), m.outerIndexPtr() + m.cols() + 1);
    inner.assign(m.innerIndexPtr(), m.innerIndexPtr() + m.nonZeros());
  }
  bool Matches(const QpSparseMatrix& m) const {
    return rows == m.rows() && cols == m.cols() &&
           SameArray(outer, m.outerIndexPtr(), m.cols() + 1) &&
           SameArray(inner, m.innerIndexPtr(), m.nonZeros());
  }
};

}  // namespace

std::string_view ToString(QpStatus s) {
  switch (s) {
    case QpStatus::kNotRun:
      return "not_run";
    case QpStatus::kSolved:
      return "solved";
    case QpStatus::kMaxIterations:
      return "max_iterations";
    case QpStatus::kPrimalInfeasible:
      return "primal_infeasible";
    case QpStatus::kDualInfeasible:
      return "dual_infeasible";
    case QpStatus::kNumericalError:
      return "numerical_error";
    case QpStatus::kBadInput:
      return "bad_input";
  }
  return "unknown";
}

std::string_view ToString(QpKktForm f) {
  switch (f) {
    case QpKktForm::kAugmented:
      return "augmented";
    case QpKktForm::kNormalEquations:
      return "normal_equations";
    case QpKktForm::kCondensed:
      return "condensed";
  }
  return "unknown";
}

std::string QpOptions::Validate() const {
  if (max_iterations < 1) return "max_iterations must be >= 1";
  if (!(tolerance > 0.0 && tolerance < 1.0)) return "tolerance must be in (0, 1)";
  if (!(infeasibility_tolerance > 0.0 && infeasibility_tolerance < 1.0)) {
    return "infeasibility_tolerance must be in (0, 1)";
  }
  if (!(regularization > 0.0 && regularization < 1.0)) return "regularization must be in (0, 1)";
  if (!(primal_regularization > 0.0 && primal_regularization < 1.0)) {
    return "primal_regularization must be in (0, 1)";
  }
  if (max_regularization_retries < 0) return "max_regularization_retries must be >= 0";
  if (!(regularization_growth > 1.0 && std::isfinite(regularization_growth))) {
    return "regularization_growth must be > 1 and finite";
  }
  if (max_refinement_steps < 0) return "max_refinement_steps must be >= 0";
  if (!(step_fraction > 0.0 && step_fraction < 1.0)) return "step_fraction must be in (0, 1)";
  if (!(warm_start_floor > 0.0 && std::isfinite(warm_start_floor))) {
    return "warm_start_floor must be > 0 and finite";
  }
  if (kkt_form != QpKktForm::kAugmented && kkt_form != QpKktForm::kNormalEquations &&
      kkt_form != QpKktForm::kCondensed) {
    return "kkt_form must be augmented, normal_equations or condensed";
  }
  if (!(condensed_weight_cap >= 1.0 && std::isfinite(condensed_weight_cap))) {
    return "condensed_weight_cap must be >= 1 and finite";
  }
  return "";
}

/// Everything a solve of one pattern needs, sized by Analyze. The inequality "sides" are the
/// finite bounds written as G·z ≤ h: side k is row side_row[k] of C with sign +1 (upper
/// bound, h = u) or −1 (lower bound, h = −l).
struct QpSolver::Workspace {
  bool analyzed = false;
  bool has_solution = false;  // the last solve of this pattern ended kSolved (warm start)
  int n = 0, p = 0, m = 0, mi = 0;
  PatternCopy h_pattern, a_pattern, c_pattern;
  std::vector<char> lower_finite, upper_finite;
  std::vector<int> side_row;
  std::vector<double> side_sign;
  qp_detail::KktSystem kkt;
  VectorXd h_side;        // mi
  VectorXd z, y, s, lam;  // iterate: n, p, mi, mi
  VectorXd dz, dy, ds, dl, ds_aff, dl_aff;
  VectorXd r_d, r_p, r_i;          // dual (n), equality (p), inequality (mi) residuals
  VectorXd hz, cz, c_side, d_row;  // H·z (n), C·z (m), per-row temporary (m), weights (m)
  VectorXd rc, t, w;               // mi temporaries
  VectorXd tmp_n, tmp_p, tmp_mi;
  double b_norm = 0.0, g_norm = 0.0, h_norm = 0.0;
  double mu = 0.0;                     // s'λ / mi
  const QpProblem* problem = nullptr;  // the problem of the solve under way
  const QpOptions* options = nullptr;

  bool Matches(const QpProblem& pr) const;
  bool Analyze(const QpProblem& pr);
  void LoadData(const QpProblem& pr);
  void SetRegularization(double growth);
  void GMultiply(const VectorXd& x, VectorXd* out);
  void SideSumsToRows(const VectorXd& v);
  void GTransposeAdd(const VectorXd& v, VectorXd* out);
  void SideWeightsToRows(const VectorXd& w_side);
  // The interior-point method (below).
  bool ColdStart();
  void WarmStart();
  void ComputeResiduals();
  bool Converged(double objective) const;
  bool FarkasCertificate(const VectorXd& y_hat, const VectorXd& lam_hat);
  bool PrimalInfeasible();
  bool DualInfeasible();
  void Newton(const VectorXd& rc_side);
  double MaxStep() const;
  bool Step();
  void Report(QpResult* result);
};

bool QpSolver::Workspace::Matches(const QpProblem& pr) const {
  if (!analyzed || !h_pattern.Matches(pr.H) || !a_pattern.Matches(pr.A) ||
      !c_pattern.Matches(pr.C)) {
    return false;
  }
  for (int i = 0; i < m; ++i) {
    if (lower_finite[i] != std::isfinite(pr.l[i]) || upper_finite[i] != std::isfinite(pr.u[i])) {
      return false;
    }
  }
  return true;
}

bool QpSolver::Workspace::Analyze(const QpProblem& pr) {
  n = static_cast<int>(pr.H.cols());
  p = static_cast<int>(pr.A.rows());
  m = static_cast<int>(pr.C.rows());
  h_pattern.Store(pr.H);
  a_pattern.Store(pr.A);
  c_pattern.Store(pr.C);
  lower_finite.assign(m, 0);
  upper_finite.assign(m, 0);
  side_row.clear();
  side_sign.clear();
  for (int i = 0; i < m; ++i) {
    upper_finite[i] = std::isfinite(pr.u[i]);
    lower_finite[i] = std::isfinite(pr.l[i]);
    if (upper_finite[i]) side_row.push_back(i), side_sign.push_back(1.0);
    if (lower_finite[i]) side_row.push_back(i), side_sign.push_back(-1.0);
  }
  mi = static_cast<int>(side_row.size());
  for (VectorXd* v : {&z, &dz, &r_d, &hz, &tmp_n}) v->setZero(n);
  for (VectorXd* v : {&y, &dy, &r_p, &tmp_p}) v->setZero(p);
  for (VectorXd* v : {&h_side, &s, &lam, &ds, &dl, &ds_aff, &dl_aff, &r_i, &rc, &t, &w, &tmp_mi}) {
    v->setZero(mi);
  }
  for (VectorXd* v : {&cz, &c_side, &d_row}) v->setZero(m);
  has_solution = false;
  std::vector<char> bounded(m);
  for (int i = 0; i < m; ++i) bounded[i] = lower_finite[i] || upper_finite[i];
  kkt.SetWeightCap(options->condensed_weight_cap);
  analyzed = kkt.Analyze(pr, bounded, options->kkt_form);
  return analyzed;
}

void QpSolver::Workspace::LoadData(const QpProblem& pr) {
  problem = &pr;
  for (int k = 0; k < mi; ++k) {
    const int i = side_row[k];
    h_side[k] = side_sign[k] > 0 ? pr.u[i] : -pr.l[i];
  }
  b_norm = pr.b.lpNorm<Eigen::Infinity>();
  g_norm = pr.g.lpNorm<Eigen::Infinity>();
  h_norm = h_side.lpNorm<Eigen::Infinity>();
  kkt.LoadValues(pr);
  SetRegularization(1.0);
}

// The regularization of the factorizations that follow, `growth` times the options': the
// augmented form's ±δ on both blocks; the normal equations' δ_p on Φ and δ on E.
void QpSolver::Workspace::SetRegularization(double growth) {
  const double delta = options->regularization * growth;
  const bool normal = kkt.form() == QpKktForm::kNormalEquations;
  kkt.SetRegularization(normal ? options->primal_regularization * growth : delta, delta);
}

// out = G·x (mi), through C·x (m).
void QpSolver::Workspace::GMultiply(const VectorXd& x, VectorXd* out) {
  Multiply(problem->C, x, &cz);
  for (int k = 0; k < mi; ++k) (*out)[k] = side_sign[k] * cz[side_row[k]];
}

// c_side = the per-row sums of ±v (m), so that G'·v = C'·c_side.
void QpSolver::Workspace::SideSumsToRows(const VectorXd& v) {
  c_side.setZero();
  for (int k = 0; k < mi; ++k) c_side[side_row[k]] += side_sign[k] * v[k];
}

// out += G'·v (n).
void QpSolver::Workspace::GTransposeAdd(const VectorXd& v, VectorXd* out) {
  SideSumsToRows(v);
  MultiplyTransposeAdd(problem->C, c_side, out);
}

// d_row = the weights of C'·diag(d_row)·C = G'·diag(w_side)·G (the signs square away).
void QpSolver::Workspace::SideWeightsToRows(const VectorXd& w_side) {
  d_row.setZero();
  for (int k = 0; k < mi; ++k) d_row[side_row[k]] += w_side[k];
}

// The start point of Mehrotra's method as cvxopt takes it: the least-squares-like solve of
//   (H + G'G)·z + A'y = −g + G'h,  A·z = b,
// then s = h − Gz and λ = −s, each shifted to be positive by 1 + its most negative entry.
bool QpSolver::Workspace::ColdStart() {
  w.setOnes();
  SideWeightsToRows(w);
  if (!kkt.Factor(d_row)) return false;
  tmp_n = -problem->g;
  tmp_mi = -h_side;
  SideSumsToRows(tmp_mi);  // G'h = C'·(row sums of ±h)
  kkt.Solve(tmp_n, problem->b, c_side, options->max_refinement_steps, &z, &y);
  if (mi == 0) return true;
  GMultiply(z, &s);
  s = h_side - s;
  lam = -s;
  const double shift_s = -s.minCoeff();
  if (shift_s >= 0.0) s.array() += 1.0 + shift_s;
  const double shift_l = -lam.minCoeff();
  if (shift_l >= 0.0) lam.array() += 1.0 + shift_l;
  return true;
}

// The previous solution, its slacks and multipliers raised to the floor (strictly interior).
void QpSolver::Workspace::WarmStart() {
  if (mi == 0) return;
  GMultiply(z, &s);
  s = (h_side - s).cwiseMax(options->warm_start_floor);
  lam = lam.cwiseMax(options->warm_start_floor);
}

// r_d = Hz + g + A'y + G'λ,  r_p = Az − b,  r_i = Gz + s − h,  μ = s'λ/mi.
void QpSolver::Workspace::ComputeResiduals() {
  MultiplySymmetricUpper(problem->H, z, &hz);
  r_d = hz + problem->g;
  MultiplyTransposeAdd(problem->A, y, &r_d);
  GTransposeAdd(lam, &r_d);
  Multiply(problem->A, z, &r_p);
  r_p -= problem->b;
  GMultiply(z, &r_i);
  r_i += s - h_side;
  mu = mi > 0 ? s.dot(lam) / mi : 0.0;
}

bool QpSolver::Workspace::Converged(double objective) const {
  const double tol = options->tolerance;
  const double primal = std::max(r_p.lpNorm<Eigen::Infinity>(), r_i.lpNorm<Eigen::Infinity>());
  const double dual = r_d.lpNorm<Eigen::Infinity>();
  return primal <= tol * (1.0 + std::max(b_norm, h_norm)) &&
         dual <= tol * (1.0 + std::max(g_norm, hz.lpNorm<Eigen::Infinity>())) &&
         mu * mi <= tol * (1.0 + std::abs(objective));
}

// Farkas: for a candidate (ŷ, λ̂ ≥ 0) with v = A'ŷ + G'λ̂ and τ = b'ŷ + h'λ̂ < 0, every
// feasible z0 has 0 ≤ s0'λ̂ = τ − z0'v, so ‖z0‖₁ ≥ −τ/‖v‖∞. Accepted when that bound is
// ≥ 1/infeasibility_tolerance. The candidates: the iterate (y, λ) and the last step
// (dy, max(dλ, 0)), which points along the diverging multipliers of an infeasible problem.
bool QpSolver::Workspace::FarkasCertificate(const VectorXd& y_hat, const VectorXd& lam_hat) {
  const double tau = problem->b.dot(y_hat) + h_side.dot(lam_hat);
  if (!(tau < 0.0)) return false;
  tmp_n.setZero();
  MultiplyTransposeAdd(problem->A, y_hat, &tmp_n);
  GTransposeAdd(lam_hat, &tmp_n);
  return tmp_n.lpNorm<Eigen::Infinity>() <= options->infeasibility_tolerance * -tau;
}

bool QpSolver::Workspace::PrimalInfeasible() {
  if (FarkasCertificate(y, lam)) return true;
  tmp_mi = dl.cwiseMax(0.0);
  return FarkasCertificate(dy, tmp_mi);
}

// A recession direction d = dz with g'd < 0: every dual-feasible (z0, y0, λ0 ≥ 0) has
// −g'd ≤ ‖(z0, y0, λ0)‖₁ · max(‖Hd‖∞, ‖Ad‖∞, max (Gd)⁺); accepted when that forces the
// dual-feasible points beyond 1/tolerance in norm.
bool QpSolver::Workspace::DualInfeasible() {
  const double descent = -problem->g.dot(dz);
  if (!(descent > 0.0)) return false;
  MultiplySymmetricUpper(problem->H, dz, &tmp_n);
  Multiply(problem->A, dz, &tmp_p);
  GMultiply(dz, &tmp_mi);
  double violation = std::max(tmp_n.lpNorm<Eigen::Infinity>(), tmp_p.lpNorm<Eigen::Infinity>());
  if (mi > 0) violation = std::max(violation, tmp_mi.maxCoeff());
  return violation <= options->infeasibility_tolerance * descent;
}

// The Newton step of the perturbed KKT conditions for the complementarity right-hand side
// rc_side (S·Λ·e − σμe plus the corrector term), with ds eliminated:
//   [H + G'WG, A'; A, 0]·(dz, dy) = (−r_d − G'S⁻¹(Λr_i − rc), −r_p),  W = S⁻¹Λ,
//   ds = −r_i − G·dz,  dλ = −S⁻¹(rc + Λ·ds).
void QpSolver::Workspace::Newton(const VectorXd& rc_side) {
  t = (lam.cwiseProduct(r_i) - rc_side).cwiseQuotient(s);
  SideSumsToRows(t);  // G't = C'·(row sums of ±t)
  tmp_n = -r_d;
  tmp_p = -r_p;
  kkt.Solve(tmp_n, tmp_p, c_side, options->max_refinement_steps, &dz, &dy);
  GMultiply(dz, &ds);
  ds = -r_i - ds;
  dl = -(rc_side + lam.cwiseProduct(ds)).cwiseQuotient(s);
}

// The largest α ≤ 1 with s + α·ds ≥ 0 and λ + α·dλ ≥ 0.
double QpSolver::Workspace::MaxStep() const {
  double alpha = 1.0;
  for (int k = 0; k < mi; ++k) {
    if (ds[k] < 0.0) alpha = std::min(alpha, -s[k] / ds[k]);
    if (dl[k] < 0.0) alpha = std::min(alpha, -lam[k] / dl[k]);
  }
  return alpha;
}

// One predictor–corrector iteration from the current residuals (the factor is current).
// Returns false if the step vanished.
bool QpSolver::Workspace::Step() {
  rc = s.cwiseProduct(lam);
  Newton(rc);  // affine-scaling predictor
  double sigma = 0.0;
  if (mi > 0) {
    const double alpha_aff = MaxStep();
    const double mu_aff = (s + alpha_aff * ds).dot(lam + alpha_aff * dl) / mi;
    sigma = std::clamp(std::pow(mu_aff / mu, 3), 0.0, 1.0);
    ds_aff = ds;
    dl_aff = dl;
    rc = s.cwiseProduct(lam) + ds_aff.cwiseProduct(dl_aff);
    rc.array() -= sigma * mu;
    Newton(rc);  // centring corrector
  }
  const double alpha = std::min(1.0, options->step_fraction * MaxStep());
  if (!(alpha > 1e-12)) return false;
  z += alpha * dz;
  y += alpha * dy;
  s += alpha * ds;
  lam += alpha * dl;
  return true;
}

// The iterate in the problem's terms: bound multipliers per row (λ_upper − λ_lower), the
// objective and residuals recomputed from z, y and the bounds themselves.
void QpSolver::Workspace::Report(QpResult* r) {
  r->z = z;
  r->y = y;
  r->lambda.setZero();
  for (int k = 0; k < mi; ++k) r->lambda[side_row[k]] += side_sign[k] * lam[k];
  MultiplySymmetricUpper(problem->H, z, &hz);
  r->objective = 0.5 * z.dot(hz) + problem->g.dot(z);
  tmp_n = hz + problem->g;
  MultiplyTransposeAdd(problem->A, y, &tmp_n);
  MultiplyTransposeAdd(problem->C, r->lambda, &tmp_n);
  r->dual_residual = tmp_n.lpNorm<Eigen::Infinity>();
  Multiply(problem->A, z, &tmp_p);
  double primal = (tmp_p - problem->b).lpNorm<Eigen::Infinity>();
  Multiply(problem->C, z, &cz);
  for (int i = 0; i < m; ++i) {
    primal = std::max({primal, cz[i] - problem->u[i], problem->l[i] - cz[i]});
  }
  r->primal_residual = primal;
  r->complementarity = mi > 0 ? s.dot(lam) : 0.0;
}

namespace {

bool IterateFinite(const VectorXd& z, const VectorXd& y, const VectorXd& s, const VectorXd& lam) {
  return z.allFinite() && y.allFinite() && s.allFinite() && lam.allFinite();
}

}  // namespace

const QpResult& QpSolver::Run(const QpProblem& problem, bool warm) {
  QpResult& r = result_;
  r.iterations = 0;
  r.factorizations = {};
  r.message.clear();
  r.warm_started = false;
  Workspace& ws = *work_;
  ws.options = &options_;
  const std::string input_problem = CheckProblem(problem);
  if (!input_problem.empty()) {
    r.status = QpStatus::kBadInput;
    r.message = input_problem;
    return r;
  }
  if (!ws.Matches(problem)) {
    r.factorizations.symbolic = 1;
    if (!ws.Analyze(problem)) {
      r.status = QpStatus::kNumericalError;
      r.message = "AMD ordering failed on the KKT pattern";
      return r;
    }
    r.z.setZero(ws.n);
    r.y.setZero(ws.p);
    r.lambda.setZero(ws.m);
  }
  ws.LoadData(problem);
  ws.kkt.ResetCount();
  r.warm_started = warm && ws.has_solution;
  ws.has_solution = false;
  if (r.warm_started) {
    ws.WarmStart();
  } else if (!ws.ColdStart()) {
    r.factorizations.numeric = ws.kkt.numeric_count();
    r.status = QpStatus::kNumericalError;
    r.message = "zero pivot in the KKT factorization of the start point";
    return r;
  }
  r.kkt_form = ws.kkt.form();
  r.status = Iterate(&ws, &r);
  r.factorizations.numeric = ws.kkt.numeric_count();
  ws.Report(&r);
  ws.has_solution = r.status == QpStatus::kSolved;
  return r;
}

// Factors K(d_row); after a zero pivot or a pivot of the wrong sign (rounding when W = S⁻¹Λ
// spans many decades) retries with δ raised by kRegularizationGrowth, a bounded number of
// times. Refinement works against δ = 0 whatever δ the factor has. Each try is one
// ldl_numeric call and counts as one numeric factorization.
bool QpSolver::FactorWithRetries(Workspace* ws) const {
  double growth = 1.0;
  for (int attempt = 0; attempt <= options_.max_regularization_retries; ++attempt) {
    ws->SetRegularization(growth);
    if (ws->kkt.Factor(ws->d_row)) return true;
    growth *= options_.regularization_growth;
  }
  return false;
}

// Mehrotra's predictor–corrector iterations until a status is reached.
QpStatus QpSolver::Iterate(Workspace* ws, QpResult* r) const {
  for (;;) {
    ws->ComputeResiduals();
    const double objective = 0.5 * ws->z.dot(ws->hz) + ws->problem->g.dot(ws->z);
    if (ws->Converged(objective)) return QpStatus::kSolved;
    if (ws->PrimalInfeasible()) {
      r->message = "the bounds and equalities admit no point (Farkas certificate in y, lambda)";
      return QpStatus::kPrimalInfeasible;
    }
    if (r->iterations == options_.max_iterations) {
      r->message = "no convergence in " + std::to_string(options_.max_iterations) + " iterations";
      return QpStatus::kMaxIterations;
    }
    ws->w = ws->lam.cwiseQuotient(ws->s);
    ws->SideWeightsToRows(ws->w);
    if (!FactorWithRetries(ws)) {
      r->message = "zero pivot or wrong inertia in the KKT factorization";
      return QpStatus::kNumericalError;
    }
    if (!ws->Step()) {
      if (ws->PrimalInfeasible()) {
        r->message = "the bounds and equalities admit no point (Farkas certificate in y, lambda)";
        return QpStatus::kPrimalInfeasible;
      }
      r->message = "the step length vanished";
      return QpStatus::kNumericalError;
    }
    ++r->iterations;
    if (ws->DualInfeasible()) {
      r->message = "the objective is unbounded below along the last step direction";
      return QpStatus::kDualInfeasible;
    }
    if (!IterateFinite(ws->z, ws->y, ws->s, ws->lam)) {
      r->message = "the iterate became non-finite";
      return QpStatus::kNumericalError;
    }
  }
}

QpSolver::QpSolver(QpOptions options) : options_(std::move(options)), work_(new Workspace) {
  const std::string problem = options_.Validate();
  if (!problem.empty()) throw std::invalid_argument("QpOptions: " + problem);
}
QpSolver::~QpSolver() = default;
QpSolver::QpSolver(QpSolver&&) noexcept = default;
QpSolver& QpSolver::operator=(QpSolver&&) noexcept = default;

const QpResult& QpSolver::Solve(const QpProblem& problem) { return Run(problem, false); }
const QpResult& QpSolver::SolveWarm(const QpProblem& problem) { return Run(problem, true); }

}  // namespace icestab
