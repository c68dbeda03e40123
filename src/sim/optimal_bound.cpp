// SPDX-License-Identifier: GPL-3.0-or-later
#include "icestab/sim/optimal_bound.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <utility>

#include <Eigen/Eigenvalues>
#include <unsupported/Eigen/AutoDiff>

#include "icestab/common/text.hpp"
#include "icestab/sim/closed_loop.hpp"
#include "icestab/sim/rk4.hpp"
#include "plant_runtime.hpp"

namespace icestab {
namespace {

constexpr int kNx = kNumStates;
constexpr int kNu = kNumControls;
// Derivatives with respect to [x (5), u (2)].
using Derivatives = Eigen::Matrix<double, kNx + kNu, 1>;
using Dual = Eigen::AutoDiffScalar<Derivatives>;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
// Relative size of J's rounding over a rollout of K steps (a few ulps per term, summed).
constexpr double kRoundingLevel = 64.0 * std::numeric_limits<double>::epsilon();

template <typename T>
using StateOf = Eigen::Matrix<T, kNx, 1>;
template <typename T>
using ControlOf = Eigen::Matrix<T, kNu, 1>;

// The simulation's RK4 step (sim/rk4.hpp's Rk4Step itself) of the aircraft alone with u
// held, ice at each stage's time, `substeps` equal sub-steps. Templated on the scalar: in
// Dual, the chain rule through the four stages of every sub-step.
template <typename T>
StateOf<T> HeldRk4(const Aircraft& ac, const IcingModel& icing, const Gust& gust, double t0,
                   double dt, int substeps, StateOf<T> x, const ControlOf<T>& u) {
  const double h = dt / substeps;
  auto f = [&](double t, const StateOf<T>& xs) {
    return LongitudinalDerivative<T>(ac, icing.At(t), xs, u, gust);
  };
  for (int j = 0; j < substeps; ++j) Rk4Step(f, t0 + j * h, h, &x);
  return x;
}

// Everything the SQP keeps between iterations (sized once per solve).
struct Trajectory {
  std::vector<ControlVector> u;
  std::vector<StateVector> x;
  double cost = 0.0;
};

// x from x0 under u; the cost, +∞ when the rollout is not finite.
void Rollout(const StepModel& model, const OptimalControlProblem& p, Trajectory* tr) {
  tr->x[0] = p.x0;
  for (int k = 0; k < p.steps; ++k) {
    tr->x[k + 1] = model.Step(k, tr->x[k], tr->u[k]);
    if (!tr->x[k + 1].allFinite()) {
      tr->cost = std::numeric_limits<double>::infinity();
      return;
    }
  }
  tr->cost = TrajectoryCost(p.cost, tr->x, tr->u);
}

ControlVector Clamp(const ControlVector& v, const OptimalControlProblem& p) {
  return v.cwiseMax(p.u_min).cwiseMin(p.u_max);
}

std::string ProblemError(const OptimalControlProblem& p, std::size_t n_start) {
  if (p.steps < 1) return "steps must be >= 1";
  if (n_start != static_cast<std::size_t>(p.steps)) {
    return "the start has " + std::to_string(n_start) + " controls, the problem " +
           std::to_string(p.steps) + " steps";
  }
  if (!p.x0.allFinite()) return "x0 is not finite";
  if (!(p.cost.dt_s > 0.0) || !std::isfinite(p.cost.dt_s)) return "dt must be > 0";
  if (!p.cost.q.allFinite() || (p.cost.q.array() < 0.0).any() || !p.cost.r.allFinite() ||
      !(p.cost.r.array() > 0.0).all()) {
    return "the state weights must be >= 0 and the control weights > 0";
  }
  if (!p.cost.x_ref.allFinite() || !p.cost.u_ref.allFinite()) return "references not finite";
  if (!p.u_min.allFinite() || !p.u_max.allFinite() || (p.u_min.array() > p.u_max.array()).any()) {
    return "bounds must be finite with u_min <= u_max";
  }
  return "";
}

// The step's QP in δz = [δu_0, δx_1, …, δu_{K−1}, δx_K] (control/qp.hpp's MPC layout) at the
// feasible trajectory `tr` with Jacobians A[k], B[k]: min ½δz'Hδz + ∇J'δz s.t. the linearized
// dynamics δx_{k+1} = A_k δx_k + B_k δu_k (δx_0 = 0), u_min − u_k ≤ δu_k ≤ u_max − u_k.
// H is J's Hessian (Gauss–Newton), plus, when `curvature` is given, the dynamics' curvature
// −Σ_i y_{k,i}∇²F_{k,i} of every step in its variables (x_k, u_k), each stage's 7×7 sum
// projected onto the positive semidefinite matrices (its negative eigenvalues set to 0) so
// that the QP stays convex. H stores every entry of the stage blocks (zeros included): one
// sparsity pattern in either mode.
void BuildStepQp(const OptimalControlProblem& p, const Trajectory& tr,
                 const std::vector<StateMatrix>& A, const std::vector<InputMatrix>& B,
                 const std::vector<StageMatrix>* curvature, QpProblem* qp) {
  const int K = p.steps;
  const int n = K * (kNx + kNu);
  const double dt = p.cost.dt_s;
  constexpr int kNv = kNx + kNu;
  std::vector<Eigen::Triplet<double, int>> h_entries, a_entries, c_entries;
  h_entries.reserve(static_cast<std::size_t>(K + 1) * kNv * (kNv + 1) / 2);
  a_entries.reserve(static_cast<std::size_t>(K) * kNx * (1 + kNx + kNu));
  c_entries.reserve(static_cast<std::size_t>(K) * kNu);
  Eigen::SelfAdjointEigenSolver<StageMatrix> eigen;
  for (int k = 0; k <= K; ++k) {
    // Stage k's variables: x_k (k ≥ 1) then u_k (k < K); their indices in δz.
    int index[kNv];
    const int first = k == 0 ? kNx : 0;
    const int last = k == K ? kNx : kNv;
    for (int a = first; a < last; ++a) {
      index[a] = a < kNx ? MpcStateIndex(k, kNx, kNu) + a : MpcInputIndex(k, kNx, kNu) + a - kNx;
    }
    StageMatrix m = StageMatrix::Zero();
    for (int i = 0; i < kNx; ++i) m(i, i) = 2.0 * dt * p.cost.q[i];
    for (int j = 0; j < kNu; ++j) m(kNx + j, kNx + j) = 2.0 * dt * p.cost.r[j];
    if (curvature != nullptr && k < K) {
      m -= (*curvature)[k];
      if (k == 0) {  // x_0 is fixed: u_0's block alone
        m.topRows<kNx>().setZero();
        m.leftCols<kNx>().setZero();
      }
      eigen.compute(m);
      m = eigen.eigenvectors() * eigen.eigenvalues().cwiseMax(0.0).asDiagonal() *
          eigen.eigenvectors().transpose();
    }
    for (int a = first; a < last; ++a) {
      for (int b = a; b < last; ++b) h_entries.emplace_back(index[a], index[b], m(a, b));
    }
  }
  qp->g.resize(n);
  qp->b = Eigen::VectorXd::Zero(K * kNx);
  qp->l.resize(K * kNu);
  qp->u.resize(K * kNu);
  for (int k = 0; k < K; ++k) {
    const int iu = MpcInputIndex(k, kNx, kNu);
    const int ix = MpcStateIndex(k + 1, kNx, kNu);
    for (int j = 0; j < kNu; ++j) {
      qp->g[iu + j] = 2.0 * dt * p.cost.r[j] * (tr.u[k][j] - p.cost.u_ref[j]);
      c_entries.emplace_back(k * kNu + j, iu + j, 1.0);
      qp->l[k * kNu + j] = p.u_min[j] - tr.u[k][j];
      qp->u[k * kNu + j] = p.u_max[j] - tr.u[k][j];
    }
    for (int i = 0; i < kNx; ++i) {
      qp->g[ix + i] = 2.0 * dt * p.cost.q[i] * (tr.x[k + 1][i] - p.cost.x_ref[i]);
    }
    for (int i = 0; i < kNx; ++i) {
      const int row = k * kNx + i;
      a_entries.emplace_back(row, ix + i, 1.0);
      for (int j = 0; j < kNu; ++j) a_entries.emplace_back(row, iu + j, -B[k](i, j));
      if (k > 0) {
        const int ix_prev = MpcStateIndex(k, kNx, kNu);
        for (int c = 0; c < kNx; ++c) a_entries.emplace_back(row, ix_prev + c, -A[k](i, c));
      }
    }
  }
  qp->H.resize(n, n);
  qp->H.setFromTriplets(h_entries.begin(), h_entries.end());
  qp->A.resize(K * kNx, n);
  qp->A.setFromTriplets(a_entries.begin(), a_entries.end());
  qp->C.resize(K * kNu, n);
  qp->C.setFromTriplets(c_entries.begin(), c_entries.end());
  qp->H.makeCompressed();
  qp->A.makeCompressed();
  qp->C.makeCompressed();
}

// The KKT residual at δz = 0 (the current point) with the QP's multipliers (SqpResult).
double KktResidual(const QpProblem& qp, const QpResult& r) {
  const Eigen::VectorXd stationarity = qp.g + qp.A.transpose() * r.y + qp.C.transpose() * r.lambda;
  double complementarity = 0.0;
  for (Eigen::Index i = 0; i < r.lambda.size(); ++i) {
    const double slack = r.lambda[i] > 0.0 ? qp.u[i] : -qp.l[i];  // distance of 0 to its side
    complementarity = std::max(complementarity, std::abs(r.lambda[i]) * std::max(slack, 0.0));
  }
  const double scale = std::max(1.0, qp.g.lpNorm<Eigen::Infinity>());
  return std::max(stationarity.lpNorm<Eigen::Infinity>(), complementarity) / scale;
}

}  // namespace

AircraftStepModel::AircraftStepModel(const Aircraft& aircraft, const IcingModel& icing,
                                     double dt_s, int substeps, std::vector<Gust> gusts)
    : ac_(aircraft), icing_(icing), dt_(dt_s), substeps_(std::max(substeps, 1)),
      gusts_(std::move(gusts)) {}

const Gust& AircraftStepModel::GustOf(int k) const {
  static const Gust kCalm{};
  return k < static_cast<int>(gusts_.size()) ? gusts_[k] : kCalm;
}

StateVector AircraftStepModel::Step(int k, const StateVector& x, const ControlVector& u) const {
  return HeldRk4<double>(ac_, icing_, GustOf(k), k * dt_, dt_, substeps_, x, u);
}

StateVector AircraftStepModel::StepWithJacobians(int k, const StateVector& x,
                                                 const ControlVector& u, StateMatrix* A,
                                                 InputMatrix* B) const {
  StateOf<Dual> xd;
  ControlOf<Dual> ud;
  for (int i = 0; i < kNx; ++i) xd[i] = Dual(x[i], kNx + kNu, i);
  for (int j = 0; j < kNu; ++j) ud[j] = Dual(u[j], kNx + kNu, kNx + j);
  const StateOf<Dual> next = HeldRk4<Dual>(ac_, icing_, GustOf(k), k * dt_, dt_, substeps_, xd, ud);
  StateVector out;
  for (int i = 0; i < kNx; ++i) {
    out[i] = next[i].value();
    A->row(i) = next[i].derivatives().head<kNx>().transpose();
    B->row(i) = next[i].derivatives().tail<kNu>().transpose();
  }
  return out;
}

bool StepModel::WeightedCurvature(int, const StateVector&, const ControlVector&, const StateVector&,
                                  double, StageMatrix*) const {
  return false;
}

bool AircraftStepModel::WeightedCurvature(int k, const StateVector& x, const ControlVector& u,
                                          const StateVector& y, double relative_step,
                                          StageMatrix* curvature) const {
  // Column a is ∂/∂v_a of the gradient [A B]'y of y'F, by central differences of the exact
  // (AD) Jacobians with the step relative_step·max(1, |v_a|) (SqpOptions::curvature_step:
  // ε^(1/3) makes truncation and rounding both ~1e-10 relative).
  StateMatrix a_plus, a_minus;
  InputMatrix b_plus, b_minus;
  for (int a = 0; a < kNx + kNu; ++a) {
    StateVector xp = x, xm = x;
    ControlVector up = u, um = u;
    double& vp = a < kNx ? xp[a] : up[a - kNx];
    double& vm = a < kNx ? xm[a] : um[a - kNx];
    const double h = relative_step * std::max(1.0, std::abs(vp));
    vp += h;
    vm -= h;
    StepWithJacobians(k, xp, up, &a_plus, &b_plus);
    StepWithJacobians(k, xm, um, &a_minus, &b_minus);
    curvature->col(a).head<kNx>() = (a_plus - a_minus).transpose() * y / (2.0 * h);
    curvature->col(a).tail<kNu>() = (b_plus - b_minus).transpose() * y / (2.0 * h);
  }
  *curvature = (0.5 * (*curvature + curvature->transpose())).eval();
  return curvature->allFinite();
}

std::vector<Gust> PlantGusts(const PlantInstance& plant, double dt_s, int steps) {
  std::vector<Gust> gusts(static_cast<std::size_t>(std::max(steps, 0)));
  if (!plant.spec.turbulence.enabled || steps <= 0) return gusts;
  detail::PlantRuntime runtime(*plant.aircraft, *plant.icing, plant.spec, plant.trim_altitude_m,
                               plant.trim_airspeed_mps, dt_s);
  for (int k = 0; k < steps; ++k) {
    if (k > 0) runtime.NextStep();
    gusts[k] = runtime.gust();
  }
  return gusts;
}

TrackingCost RunCost(double dt_s, double h_ref_m, double u_ref_mps, const ControlVector& u_trim) {
  TrackingCost c;
  c.dt_s = dt_s;
  c.q[kH] = 1.0;
  c.q[kU] = 1.0;
  c.x_ref[kH] = h_ref_m;
  c.x_ref[kU] = u_ref_mps;
  c.r.setOnes();
  c.u_ref = u_trim;
  return c;
}

double TrajectoryCost(const TrackingCost& cost, const std::vector<StateVector>& x,
                      const std::vector<ControlVector>& u) {
  double j = 0.0;
  for (std::size_t k = 0; k < u.size(); ++k) {
    const StateVector ex = x[k + 1] - cost.x_ref;
    const ControlVector eu = u[k] - cost.u_ref;
    j += cost.dt_s * (ex.cwiseProduct(ex).dot(cost.q) + eu.cwiseProduct(eu).dot(cost.r));
  }
  return j;
}

std::string_view ToString(SqpStatus s) {
  switch (s) {
    case SqpStatus::kNotRun: return "not_run";
    case SqpStatus::kSolved: return "solved";
    case SqpStatus::kMaxIterations: return "max_iterations";
    case SqpStatus::kLineSearchFailed: return "line_search_failed";
    case SqpStatus::kQpFailed: return "qp_failed";
    case SqpStatus::kBadInput: return "bad_input";
  }
  return "unknown";
}

std::string SqpOptions::Validate() const {
  if (max_iterations < 1) {
    return "max_iterations must be >= 1 (got " + std::to_string(max_iterations) + ")";
  }
  if (!(tolerance > 0.0 && std::isfinite(tolerance))) {
    return "tolerance must be > 0 and finite (got " + FormatExact(tolerance) + ")";
  }
  if (!(armijo > 0.0 && armijo < 1.0)) {
    return "armijo must be in (0, 1) (got " + FormatExact(armijo) + ")";
  }
  if (!(backtrack > 0.0 && backtrack < 1.0)) {
    return "backtrack must be in (0, 1) (got " + FormatExact(backtrack) + ")";
  }
  if (max_backtracks < 0) {
    return "max_backtracks must be >= 0 (got " + std::to_string(max_backtracks) + ")";
  }
  if (max_rounding_steps < 0) {
    return "max_rounding_steps must be >= 0 (got " + std::to_string(max_rounding_steps) + ")";
  }
  if (!(curvature_step > 0.0 && curvature_step < 1.0)) {
    return "curvature_step must be in (0, 1) (got " + FormatExact(curvature_step) + ")";
  }
  if (std::string e = qp.Validate(); !e.empty()) return "qp." + e;
  return "";
}

SqpResult SolveOptimalControl(const StepModel& model, const OptimalControlProblem& p,
                              const std::vector<ControlVector>& u_start,
                              const SqpOptions& options) {
  SqpResult result;
  result.kkt_residual = kNaN;
  if (std::string e = options.Validate(); !e.empty()) {
    result.status = SqpStatus::kBadInput;
    result.message = "invalid SqpOptions: " + e;
    return result;
  }
  if (std::string e = ProblemError(p, u_start.size()); !e.empty()) {
    result.status = SqpStatus::kBadInput;
    result.message = e;
    return result;
  }
  for (const ControlVector& u : u_start) {
    if (!u.allFinite()) {
      result.status = SqpStatus::kBadInput;
      result.message = "the start controls are not finite";
      return result;
    }
  }
  const int K = p.steps;
  Trajectory current, trial;
  current.u.resize(K);
  current.x.resize(K + 1);
  for (int k = 0; k < K; ++k) current.u[k] = Clamp(u_start[k], p);
  Rollout(model, p, &current);
  trial = current;
  result.start_cost = current.cost;
  auto finish = [&](SqpStatus status, std::string message) {
    result.status = status;
    result.message = std::move(message);
    result.cost = current.cost;
    result.u = current.u;
    result.x = current.x;
    return result;
  };
  if (!std::isfinite(current.cost)) {
    return finish(SqpStatus::kBadInput, "the rollout of the start controls is not finite");
  }

  std::vector<StateMatrix> A(K);
  std::vector<InputMatrix> B(K);
  std::vector<StageMatrix> curvature(K);
  Eigen::VectorXd y;  // the dynamics rows' multipliers of the last QP (empty before the first)
  QpProblem qp;
  QpSolver solver(options.qp);
  for (int iter = 0;; ++iter) {
    for (int k = 0; k < K; ++k) model.StepWithJacobians(k, current.x[k], current.u[k], &A[k], &B[k]);
    bool exact = options.exact_curvature && y.size() == K * kNx;
    for (int k = 0; k < K && exact; ++k) {
      exact = model.WeightedCurvature(k, current.x[k], current.u[k], y.segment<kNx>(k * kNx),
                                      options.curvature_step, &curvature[k]);
    }
    if (exact) ++result.exact_curvature_iterations;
    BuildStepQp(p, current, A, B, exact ? &curvature : nullptr, &qp);
    const QpResult& r = solver.SolveWarm(qp);
    ++result.iterations;
    result.qp_iterations += r.iterations;
    if (r.status != QpStatus::kSolved) {
      result.kkt_residual = kNaN;
      return finish(SqpStatus::kQpFailed,
                    "the QP of iteration " + std::to_string(iter) + " ended " +
                        std::string(ToString(r.status)) + ": " + r.message);
    }
    result.kkt_residual = KktResidual(qp, r);
    y = r.y;
    if (result.kkt_residual <= options.tolerance) return finish(SqpStatus::kSolved, "");
    if (result.iterations >= options.max_iterations) {
      return finish(SqpStatus::kMaxIterations,
                    std::to_string(result.iterations) + " QPs solved, KKT residual not reached");
    }
    // Armijo backtracking on J along the rollout of u + α·δu (feasible by construction).
    // A predicted decrease below J's rounding cannot be measured along the rollout: the point
    // is stationary to working precision, but not to the tolerance. Then the full step is
    // taken if J does not rise by more than its rounding nor above the start's J, at most
    // options.max_rounding_steps times.
    const double slope = qp.g.dot(r.z);
    const double rounding = kRoundingLevel * std::max(1.0, current.cost);
    // trial = the rollout of u + α·δu, clamped into the bounds.
    auto roll_out_step = [&](double alpha) {
      for (int k = 0; k < K; ++k) {
        const ControlVector du = r.z.segment<kNu>(MpcInputIndex(k, kNx, kNu));
        trial.u[k] = Clamp(current.u[k] + alpha * du, p);
      }
      Rollout(model, p, &trial);
    };
    if (std::abs(slope) <= rounding && result.rounding_steps < options.max_rounding_steps) {
      roll_out_step(1.0);
      if (trial.cost <= current.cost + rounding && trial.cost <= result.start_cost) {
        ++result.rounding_steps;
        std::swap(current, trial);
        continue;
      }
    }
    if (!(slope < 0.0) || -slope <= rounding) {
      std::ostringstream m;
      m << "the step's predicted decrease " << -slope << " is at J's rounding level (J = "
        << current.cost << "); KKT residual " << result.kkt_residual;
      return finish(SqpStatus::kLineSearchFailed, m.str());
    }
    double alpha = 1.0;
    bool accepted = false;
    for (int b = 0; b <= options.max_backtracks && -alpha * slope > rounding; ++b) {
      roll_out_step(alpha);
      if (trial.cost < current.cost && trial.cost <= current.cost + options.armijo * alpha * slope) {
        accepted = true;
        break;
      }
      alpha *= options.backtrack;
    }
    if (!accepted) {
      std::ostringstream m;
      m << "no decrease along the step of iteration " << iter << " (directional derivative "
        << slope << ")";
      return finish(SqpStatus::kLineSearchFailed, m.str());
    }
    std::swap(current, trial);
  }
}

SqpResult SolveRunBound(const PlantInstance& plant, const StateVector& x0,
                        const ControlVector& u_trim, const ClosedLoopOptions& options,
                        int substeps, const std::vector<ControlVector>& charged,
                        const SqpOptions& sqp) {
  const double dt = options.simulation.dt_s;
  const int steps = static_cast<int>(charged.size());
  const Aircraft& ac = *plant.aircraft;
  const AircraftStepModel model(ac, *plant.icing, dt, substeps, PlantGusts(plant, dt, steps));
  OptimalControlProblem p;
  p.x0 = x0;
  p.steps = steps;
  p.cost = RunCost(dt, options.h_ref_m, options.u_ref_mps, u_trim);
  p.u_min << ac.limits.elevator_min_rad, ac.limits.throttle_min;
  p.u_max << ac.limits.elevator_max_rad, ac.limits.throttle_max;
  // A run that diverged may have charged controls whose held rollout leaves the finite
  // numbers before the run's end (ARS-LQR's and LTV-MPC's controls are not held in flight):
  // then the SQP starts from the trim controls held, and says so.
  StateVector x = x0;
  bool finite = true;
  for (int k = 0; k < steps && finite; ++k) {
    x = model.Step(k, x, charged[k].cwiseMax(p.u_min).cwiseMin(p.u_max));
    finite = x.allFinite();
  }
  if (finite) return SolveOptimalControl(model, p, charged, sqp);
  SqpResult r = SolveOptimalControl(model, p, std::vector<ControlVector>(steps, u_trim), sqp);
  r.message = "started from the trim controls (the run's controls, held, do not give a finite "
              "rollout)" + (r.message.empty() ? std::string() : ": " + r.message);
  return r;
}

}  // namespace icestab
