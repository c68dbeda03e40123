// SPDX-License-Identifier: GPL-3.0-or-later
// The optimal-cost bound's SQP (include/icestab/sim/optimal_bound.hpp): the RK4 step's exact
// Jacobians against central finite differences; on a linear-quadratic problem with no active
// bound, the SQP's answer against the finite-horizon discrete LQR (an affine Riccati recursion,
// dynamic programming, nothing shared with the QP); on the aircraft, a climb from the trim
// controls: solved with KKT ≤ 1e-6, within the limits, a rollout of its controls, and never
// above the start's cost; the options (SqpOptions): each invalid value a bad_input, the
// curvature and the rounding-level full steps each changing the solve.
#include "icestab/sim/optimal_bound.hpp"

#include <cmath>
#include <cstdio>
#include <functional>
#include <limits>
#include <string>
#include <vector>

#include <Eigen/Dense>
#include <gtest/gtest.h>

#include "support/test_aircraft.hpp"

namespace icestab {
namespace {

using testing::TwinOtter;

// A point off the trim (in w, q, θ, u, δe, δt) where the step is nonlinear in every variable.
struct OffTrimPoint {
  StateVector x;
  ControlVector u;
};
OffTrimPoint OffTrim(const testing::TrimStart& start) {
  OffTrimPoint p{start.trim.x, start.trim.u};
  p.x[kW] += 1.5;
  p.x[kQ] += 0.05;
  p.x[kTheta] -= 0.03;
  p.x[kU] += 2.0;
  p.u[kElevator] += 0.04;
  p.u[kThrottle] += 0.1;
  return p;
}

// A climb of `steps` steps of 0.1 s to 1800 m at 57.25 m/s (J's own weights, the trim's
// controls as u_ref) within the aircraft's limits, from the trim displaced by dh_m in height,
// in growing ice (3 mm/min), calm air, one RK4 step per step; started from the trim's controls.
struct Climb {
  Climb(int steps, double dh_m) {
    p.steps = steps;
    p.x0 = start.trim.x;
    p.x0[kH] += dh_m;
    p.cost = RunCost(0.1, 1800.0, 57.25, start.trim.u);
    const Aircraft& ac = TwinOtter();
    p.u_min << ac.limits.elevator_min_rad, ac.limits.throttle_min;
    p.u_max << ac.limits.elevator_max_rad, ac.limits.throttle_max;
    u_start.assign(steps, start.trim.u);
  }
  Climb(const Climb&) = delete;  // the model refers to the member ice
  Climb& operator=(const Climb&) = delete;

  const testing::TrimStart start;
  const IcingModel ice = testing::TwinOtterIce(3.0);
  const AircraftStepModel model{TwinOtter(), ice, 0.1, 1};
  OptimalControlProblem p;
  std::vector<ControlVector> u_start;
};

// Central differences of the step in each variable v of [x, u], the step 1e-6·max(1, |v|):
// column v of [A B].
void FiniteDifferenceJacobians(const StepModel& m, int k, const StateVector& x,
                               const ControlVector& u, StateMatrix* A, InputMatrix* B) {
  for (int a = 0; a < kNumStates + kNumControls; ++a) {
    StateVector xp = x, xm = x;
    ControlVector up = u, um = u;
    double& vp = a < kNumStates ? xp[a] : up[a - kNumStates];
    double& vm = a < kNumStates ? xm[a] : um[a - kNumStates];
    const double h = 1e-6 * std::max(1.0, std::abs(vp));
    vp += h;
    vm -= h;
    const StateVector column = (m.Step(k, xp, up) - m.Step(k, xm, um)) / (2.0 * h);
    if (a < kNumStates) {
      A->col(a) = column;
    } else {
      B->col(a - kNumStates) = column;
    }
  }
}

TEST(OptimalBound, Rk4StepJacobiansEqualFiniteDifferences) {
  const testing::TrimStart start;
  const IcingModel ice = testing::TwinOtterIce(3.0);
  // Off the trim, in growing ice (t = 40 s), in a gust, with one and with three sub-steps.
  const auto [x, u] = OffTrim(start);
  for (int substeps : {1, 3}) {
    const AircraftStepModel model(TwinOtter(), ice, 0.1, substeps,
                                  std::vector<Gust>(401, Gust{1.2, -0.8}));
    StateMatrix A, A_fd;
    InputMatrix B, B_fd;
    const StateVector next = model.StepWithJacobians(400, x, u, &A, &B);
    EXPECT_EQ(next, model.Step(400, x, u)) << "the AD step's value is the double step's";
    FiniteDifferenceJacobians(model, 400, x, u, &A_fd, &B_fd);
    // Central differences at h ~ 1e-6 relative: truncation ~ h² and rounding ~ ε/h ≈ 1e-10.
    EXPECT_LE((A - A_fd).lpNorm<Eigen::Infinity>(), 1e-7 * std::max(1.0, A.lpNorm<Eigen::Infinity>()))
        << "substeps " << substeps << "\nA\n" << A << "\nfinite differences\n" << A_fd;
    EXPECT_LE((B - B_fd).lpNorm<Eigen::Infinity>(), 1e-7 * std::max(1.0, B.lpNorm<Eigen::Infinity>()))
        << "substeps " << substeps << "\nB\n" << B << "\nfinite differences\n" << B_fd;
    // A is the step's transition, to second order e^{dt·∂f/∂x} ≈ I + dt·F + dt²/2·F², with
    // F the field's Jacobian at the step's start; not ∂f/∂x itself.
    Linearization lin;
    Linearize(TwinOtter(), ice.At(40.0), x, u, Gust{1.2, -0.8}, &lin);
    const StateMatrix F = 0.1 * lin.A;
    const StateMatrix second_order = StateMatrix::Identity() + F + 0.5 * F * F;
    EXPECT_LT((A - second_order).norm(), 0.05 * F.norm()) << "A\n" << A << "\nI + F + F²/2\n" << second_order;
  }
}

// x_{k+1} = A x + B u (the model under test) with fixed matrices.
class LinearStepModel : public StepModel {
 public:
  LinearStepModel(StateMatrix a, InputMatrix b) : a_(std::move(a)), b_(std::move(b)) {}
  StateVector Step(int, const StateVector& x, const ControlVector& u) const override {
    return a_ * x + b_ * u;
  }
  StateVector StepWithJacobians(int k, const StateVector& x, const ControlVector& u,
                                StateMatrix* A, InputMatrix* B) const override {
    *A = a_;
    *B = b_;
    return Step(k, x, u);
  }

 private:
  StateMatrix a_;
  InputMatrix b_;
};

// The finite-horizon affine LQR by dynamic programming: V_k(x) = x'P_k x + 2p_k'x + c, V_K = 0;
// per stage min_u dt·[(y − x̄)'Q(y − x̄) + (u − ū)'R(u − ū)] + V_{k+1}(y), y = Ax + Bu.
std::vector<ControlVector> DiscreteLqrControls(const StateMatrix& A, const InputMatrix& B,
                                               const TrackingCost& c, const StateVector& x0,
                                               int K) {
  const StateMatrix Q = (c.dt_s * c.q).asDiagonal();
  const Eigen::Matrix2d R = (c.dt_s * c.r).asDiagonal();
  std::vector<Eigen::Matrix<double, 2, 5>> gains(K);
  std::vector<ControlVector> offsets(K);
  StateMatrix P = StateMatrix::Zero();
  StateVector p = StateVector::Zero();
  for (int k = K - 1; k >= 0; --k) {
    const StateMatrix Pt = Q + P;
    const StateVector pt = p - Q * c.x_ref;
    const Eigen::Matrix2d M = B.transpose() * Pt * B + R;
    const Eigen::Matrix<double, 2, 5> G = M.ldlt().solve(B.transpose() * Pt * A);
    const ControlVector kappa = M.ldlt().solve(R * c.u_ref - B.transpose() * pt);
    const StateMatrix Acl = A - B * G;
    P = Acl.transpose() * Pt * Acl + G.transpose() * R * G;
    p = Acl.transpose() * (Pt * B * kappa + pt) - G.transpose() * R * (kappa - c.u_ref);
    gains[k] = G;
    offsets[k] = kappa;
  }
  std::vector<ControlVector> u(K);
  StateVector x = x0;
  for (int k = 0; k < K; ++k) {
    u[k] = -gains[k] * x + offsets[k];
    x = A * x + B * u[k];
  }
  return u;
}

// y'F's Hessian by second central differences of the double step (nothing of the AD or of the
// curvature's own differences): ∂²/∂v_a∂v_b ≈ [φ(+a+b) − φ(+a−b) − φ(−a+b) + φ(−a−b)]/(4 h_a h_b).
TEST(OptimalBound, WeightedCurvatureEqualsSecondDifferencesOfTheStep) {
  const testing::TrimStart start;
  const IcingModel ice = testing::TwinOtterIce(3.0);
  const auto [x, u] = OffTrim(start);
  StateVector y;
  y << 0.7, -1.3, 25.0, -4.0, 0.02;  // multipliers of the five dynamics rows
  const AircraftStepModel model(TwinOtter(), ice, 0.1, 2, std::vector<Gust>(401, Gust{1.2, -0.8}));
  StageMatrix w;
  ASSERT_TRUE(model.WeightedCurvature(400, x, u, y, SqpOptions{}.curvature_step, &w));
  EXPECT_EQ(w, w.transpose());
  constexpr int kNv = kNumStates + kNumControls;
  auto phi = [&](const Eigen::Matrix<double, kNv, 1>& v) {
    return y.dot(model.Step(400, v.head<kNumStates>(), v.tail<kNumControls>()));
  };
  Eigen::Matrix<double, kNv, 1> v;
  v << x, u;
  StageMatrix w_fd;
  for (int a = 0; a < kNv; ++a) {
    for (int b = 0; b < kNv; ++b) {
      const double ha = 1e-4 * std::max(1.0, std::abs(v[a]));
      const double hb = 1e-4 * std::max(1.0, std::abs(v[b]));
      auto at = [&](double sa, double sb) {
        Eigen::Matrix<double, kNv, 1> p = v;
        p[a] += sa * ha;
        p[b] += sb * hb;
        return phi(p);
      };
      w_fd(a, b) = (at(1, 1) - at(1, -1) - at(-1, 1) + at(-1, -1)) / (4.0 * ha * hb);
    }
  }
  // Second differences at h ~ 1e-4 relative: truncation ~ h², rounding ~ ε·|φ|/h² ≈ 1e-5·|φ|.
  const double tol = 1e-4 * std::max(1.0, w.lpNorm<Eigen::Infinity>());
  EXPECT_LE((w - w_fd).lpNorm<Eigen::Infinity>(), tol) << "curvature\n" << w << "\nsecond differences\n" << w_fd;
  // Not trivially small: the step is nonlinear in every direction tested.
  EXPECT_GT(w.lpNorm<Eigen::Infinity>(), 1e-3);
  // The default of StepModel: not provided.
  class Plain : public StepModel {
   public:
    StateVector Step(int, const StateVector& s, const ControlVector&) const override { return s; }
    StateVector StepWithJacobians(int, const StateVector& s, const ControlVector&, StateMatrix* A,
                                  InputMatrix* B) const override {
      A->setIdentity();
      B->setZero();
      return s;
    }
  } plain;
  EXPECT_FALSE(plain.WeightedCurvature(0, x, u, y, SqpOptions{}.curvature_step, &w));
}

TEST(OptimalBound, LinearQuadraticProblemEqualsTheDiscreteLqr) {
  // A lightly damped, partly unstable 5-state system with 2 inputs (fixed numbers).
  StateMatrix A;
  A << 1.02, 0.1, 0.0, 0.0, 0.01,  //
      -0.05, 0.95, 0.08, 0.0, 0.0,  //
      0.0, -0.1, 0.9, 0.05, 0.0,    //
      0.0, 0.0, 0.1, 1.0, 0.0,      //
      0.02, 0.0, 0.0, -0.03, 0.99;
  InputMatrix B;
  B << 0.0, 0.05, 0.1, 0.0, 0.0, 0.02, 0.01, 0.0, 0.0, 0.08;
  const LinearStepModel model(A, B);
  OptimalControlProblem p;
  p.steps = 80;
  p.x0 << 3.0, -1.0, 0.5, 0.2, -2.0;
  p.cost.dt_s = 0.1;
  p.cost.q << 1.0, 0.0, 0.3, 0.0, 2.0;
  p.cost.x_ref << 1.0, 0.0, 0.0, 0.0, 0.5;
  p.cost.r << 0.5, 1.5;
  p.cost.u_ref << 0.1, -0.2;
  p.u_min = ControlVector::Constant(-1e3);  // never active
  p.u_max = ControlVector::Constant(1e3);
  const std::vector<ControlVector> start(p.steps, ControlVector::Zero());
  const SqpResult r = SolveOptimalControl(model, p, start);
  ASSERT_EQ(r.status, SqpStatus::kSolved) << r.message;
  EXPECT_LE(r.kkt_residual, 1e-8);
  EXPECT_LE(r.iterations, 3) << "the QP of a linear-quadratic problem is the problem";
  const std::vector<ControlVector> lqr = DiscreteLqrControls(A, B, p.cost, p.x0, p.steps);
  double max_diff = 0.0, max_u = 0.0;
  for (int k = 0; k < p.steps; ++k) {
    max_diff = std::max(max_diff, (r.u[k] - lqr[k]).lpNorm<Eigen::Infinity>());
    max_u = std::max(max_u, lqr[k].lpNorm<Eigen::Infinity>());
  }
  EXPECT_LE(max_diff, 1e-6 * max_u) << "largest control " << max_u;
  std::vector<StateVector> x_lqr(p.steps + 1);
  x_lqr[0] = p.x0;
  for (int k = 0; k < p.steps; ++k) x_lqr[k + 1] = A * x_lqr[k] + B * lqr[k];
  const double j_lqr = TrajectoryCost(p.cost, x_lqr, lqr);
  EXPECT_NEAR(r.cost, j_lqr, 1e-9 * j_lqr);
  EXPECT_LT(r.cost, r.start_cost);
}

TEST(OptimalBound, ActiveBoundsAreHeldAndTheCostStaysBelowTheUnconstrained) {
  // The same problem with tight bounds: the bounds hold at every step, some are active, and
  // the cost lies between the unconstrained optimum and the start.
  StateMatrix A = StateMatrix::Identity();
  A(0, 1) = 0.1;
  A(1, 2) = 0.1;
  InputMatrix B = InputMatrix::Zero();
  B(2, 0) = 0.1;
  B(4, 1) = 0.1;
  const LinearStepModel model(A, B);
  OptimalControlProblem p;
  p.steps = 60;
  p.x0 << 5.0, 0.0, 0.0, 0.0, -3.0;
  p.cost.dt_s = 0.1;
  p.cost.q << 1.0, 0.1, 0.0, 0.0, 1.0;
  p.cost.r << 0.01, 0.01;
  p.u_min = ControlVector::Constant(-0.5);
  p.u_max = ControlVector::Constant(0.5);
  const SqpResult r = SolveOptimalControl(model, p, std::vector<ControlVector>(p.steps, ControlVector::Zero()));
  ASSERT_EQ(r.status, SqpStatus::kSolved) << r.message;
  EXPECT_LE(r.kkt_residual, 1e-6);
  int active = 0;
  for (const ControlVector& u : r.u) {
    EXPECT_TRUE((u.array() >= p.u_min.array()).all() && (u.array() <= p.u_max.array()).all());
    if ((u - p.u_min).minCoeff() < 1e-6 || (p.u_max - u).minCoeff() < 1e-6) ++active;
  }
  EXPECT_GT(active, 0) << "the test needs active bounds";
  OptimalControlProblem free = p;
  free.u_min = ControlVector::Constant(-1e3);
  free.u_max = ControlVector::Constant(1e3);
  const SqpResult unconstrained = SolveOptimalControl(model, free, r.u);
  ASSERT_EQ(unconstrained.status, SqpStatus::kSolved) << unconstrained.message;
  EXPECT_LT(unconstrained.cost, r.cost);
  EXPECT_LT(r.cost, r.start_cost);
}

TEST(OptimalBound, AircraftClimbFromTheTrimControlsIsSolvedBelowTheStart) {
  const Climb climb(200, 0.0);  // 20 s
  const SqpResult r = SolveOptimalControl(climb.model, climb.p, climb.u_start);
  ASSERT_EQ(r.status, SqpStatus::kSolved) << r.message << " KKT " << r.kkt_residual;
  EXPECT_LE(r.kkt_residual, 1e-6);
  EXPECT_LT(r.cost, 0.9 * r.start_cost) << "a climb of 87 m does better than the trim's controls";
  ASSERT_EQ(r.x.size(), static_cast<std::size_t>(climb.p.steps) + 1);
  StateVector x = climb.p.x0;
  for (int k = 0; k < climb.p.steps; ++k) {
    EXPECT_TRUE((r.u[k].array() >= climb.p.u_min.array()).all() &&
                (r.u[k].array() <= climb.p.u_max.array()).all());
    x = climb.model.Step(k, x, r.u[k]);
  }
  EXPECT_EQ(x, r.x.back()) << "the trajectory is the rollout of its controls";
  EXPECT_DOUBLE_EQ(r.cost, TrajectoryCost(climb.p.cost, r.x, r.u));
  // From its own answer the method cannot get worse; the throttle saturates in a climb.
  const SqpResult again = SolveOptimalControl(climb.model, climb.p, r.u);
  EXPECT_LE(again.cost, r.cost);
  EXPECT_EQ(again.start_cost, r.cost);
}

// The dynamics' curvature in the Hessian (SqpOptions::exact_curvature) against Gauss–Newton
// alone on the same climb: the same optimum (a different J* or a worse one would mean a wrong
// sign, index or stage of the curvature), in fewer QPs, every QP after the first with it.
TEST(OptimalBound, CurvatureReachesGaussNewtonsOptimumInFewerQps) {
  const Climb climb(200, -5.0);  // off the trim: the multipliers are far from zero from the start
  SqpOptions gauss_newton;
  gauss_newton.exact_curvature = false;
  gauss_newton.max_iterations = 400;
  const SqpResult gn = SolveOptimalControl(climb.model, climb.p, climb.u_start, gauss_newton);
  const SqpResult newton = SolveOptimalControl(climb.model, climb.p, climb.u_start);
  ASSERT_EQ(gn.status, SqpStatus::kSolved) << gn.message << " KKT " << gn.kkt_residual;
  ASSERT_EQ(newton.status, SqpStatus::kSolved) << newton.message << " KKT " << newton.kkt_residual;
  EXPECT_EQ(gn.exact_curvature_iterations, 0);
  EXPECT_EQ(newton.exact_curvature_iterations, newton.iterations - 1);
  EXPECT_LT(newton.iterations, gn.iterations);
  EXPECT_NEAR(newton.cost, gn.cost, 1e-8 * gn.cost) << "Gauss-Newton " << gn.iterations
                                                    << " QPs, with the curvature " << newton.iterations;
  EXPECT_LE(newton.cost, newton.start_cost);
  std::printf("[ sqp      ] Gauss-Newton %d QPs (J %.12g), with the curvature %d QPs (J %.12g)\n",
              gn.iterations, gn.cost, newton.iterations, newton.cost);
}

// 4 steps of x_{k+1} = x_k + [u_k; 0], from 0, the control weighted, |u| ≤ 1: valid, and
// optimal at u = 0.
OptimalControlProblem SmallProblem() {
  OptimalControlProblem p;
  p.steps = 4;
  p.cost.r.setOnes();
  p.u_min = ControlVector::Constant(-1.0);
  p.u_max = ControlVector::Constant(1.0);
  return p;
}

TEST(OptimalBound, BadInputIsAStatus) {
  const LinearStepModel model(StateMatrix::Identity(), InputMatrix::Identity());
  OptimalControlProblem p = SmallProblem();
  SqpResult r = SolveOptimalControl(model, p, std::vector<ControlVector>(3, ControlVector::Zero()));
  EXPECT_EQ(r.status, SqpStatus::kBadInput);
  EXPECT_NE(r.message.find("3 controls"), std::string::npos) << r.message;
  p.u_min[0] = 2.0;
  r = SolveOptimalControl(model, p, std::vector<ControlVector>(4, ControlVector::Zero()));
  EXPECT_EQ(r.status, SqpStatus::kBadInput);
  EXPECT_EQ(ToString(r.status), "bad_input");
}

// Every invalid value of every option is a bad_input (not a throw: the QP solver's constructor
// would throw on invalid QpOptions) whose message names the field and the value given.
TEST(OptimalBound, InvalidOptionsAreBadInputNamingTheField) {
  const LinearStepModel model(StateMatrix::Identity(), InputMatrix::Identity());
  const OptimalControlProblem p = SmallProblem();
  const std::vector<ControlVector> u_start(p.steps, ControlVector::Zero());
  ASSERT_EQ(SqpOptions{}.Validate(), "");
  ASSERT_EQ(SolveOptimalControl(model, p, u_start).status, SqpStatus::kSolved)
      << "the problem itself is valid";
  constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
  constexpr double kInf = std::numeric_limits<double>::infinity();
  struct Case {
    std::string field;  // as the message names it
    std::string given;  // the value as the message prints it ("" for the QP's options)
    std::function<void(SqpOptions*)> set;
  };
  const std::vector<Case> cases = {
      {"max_iterations", "0", [](SqpOptions* o) { o->max_iterations = 0; }},
      {"max_iterations", "-3", [](SqpOptions* o) { o->max_iterations = -3; }},
      {"tolerance", "0", [](SqpOptions* o) { o->tolerance = 0.0; }},
      {"tolerance", "-1e-06", [](SqpOptions* o) { o->tolerance = -1e-6; }},
      {"tolerance", "nan", [=](SqpOptions* o) { o->tolerance = kNaN; }},
      {"tolerance", "inf", [=](SqpOptions* o) { o->tolerance = kInf; }},
      {"armijo", "0", [](SqpOptions* o) { o->armijo = 0.0; }},
      {"armijo", "1", [](SqpOptions* o) { o->armijo = 1.0; }},
      {"armijo", "nan", [=](SqpOptions* o) { o->armijo = kNaN; }},
      {"backtrack", "0", [](SqpOptions* o) { o->backtrack = 0.0; }},
      {"backtrack", "1.5", [](SqpOptions* o) { o->backtrack = 1.5; }},
      {"backtrack", "nan", [=](SqpOptions* o) { o->backtrack = kNaN; }},
      {"max_backtracks", "-1", [](SqpOptions* o) { o->max_backtracks = -1; }},
      {"max_rounding_steps", "-1", [](SqpOptions* o) { o->max_rounding_steps = -1; }},
      {"curvature_step", "0", [](SqpOptions* o) { o->curvature_step = 0.0; }},
      {"curvature_step", "-6e-06", [](SqpOptions* o) { o->curvature_step = -6e-6; }},
      {"curvature_step", "1", [](SqpOptions* o) { o->curvature_step = 1.0; }},
      {"curvature_step", "nan", [=](SqpOptions* o) { o->curvature_step = kNaN; }},
      {"curvature_step", "inf", [=](SqpOptions* o) { o->curvature_step = kInf; }},
      {"qp.max_iterations", "", [](SqpOptions* o) { o->qp.max_iterations = 0; }},
      {"qp.tolerance", "", [](SqpOptions* o) { o->qp.tolerance = 0.0; }},
      {"qp.step_fraction", "", [](SqpOptions* o) { o->qp.step_fraction = 1.0; }},
  };
  for (const Case& c : cases) {
    SqpOptions options;
    c.set(&options);
    const std::string problem = options.Validate();
    EXPECT_EQ(problem.rfind(c.field + " must", 0), 0u)
        << c.field << " = " << c.given << ": " << problem;
    if (!c.given.empty()) {
      EXPECT_NE(problem.find("(got " + c.given + ")"), std::string::npos) << problem;
    }
    SqpResult r;
    EXPECT_NO_THROW(r = SolveOptimalControl(model, p, u_start, options)) << c.field;
    EXPECT_EQ(r.status, SqpStatus::kBadInput) << c.field << " = " << c.given;
    EXPECT_EQ(r.message, "invalid SqpOptions: " + problem);
    EXPECT_EQ(r.iterations, 0);
    EXPECT_TRUE(r.u.empty() && r.x.empty());
  }
}

// SqpOptions::max_rounding_steps on a 5 s climb from the trim, whose predicted decrease falls
// below J's rounding before the KKT residual reaches 1e-8 (and, at the default tolerance, before
// 1e-6): the cap is the number of full steps taken there, and each brings the residual down.
TEST(OptimalBound, RoundingLevelStepsAreCappedByTheirOption) {
  const Climb climb(50, 0.0);
  auto solve = [&](double tolerance, int max_rounding_steps) {
    SqpOptions options;
    options.tolerance = tolerance;
    options.max_rounding_steps = max_rounding_steps;
    const SqpResult r = SolveOptimalControl(climb.model, climb.p, climb.u_start, options);
    std::printf(
        "[ sqp      ] tolerance %g, max_rounding_steps %d: %s after %d QPs, %d rounding-level "
        "steps, KKT %.3g, J %.15g\n",
        tolerance, max_rounding_steps, std::string(ToString(r.status)).c_str(), r.iterations,
        r.rounding_steps, r.kkt_residual, r.cost);
    EXPECT_LE(r.cost, r.start_cost);
    return r;
  };
  const SqpResult uncapped = solve(1e-8, SqpOptions{}.max_rounding_steps);
  const SqpResult three = solve(1e-8, 3);
  const SqpResult none = solve(1e-8, 0);
  ASSERT_EQ(uncapped.status, SqpStatus::kSolved) << uncapped.message;
  EXPECT_GT(uncapped.rounding_steps, 3) << "the test needs more rounding-level steps than the cap";
  EXPECT_LE(uncapped.rounding_steps, SqpOptions{}.max_rounding_steps);
  EXPECT_LE(uncapped.kkt_residual, 1e-8);
  EXPECT_EQ(three.rounding_steps, 3);
  EXPECT_EQ(three.status, SqpStatus::kLineSearchFailed) << three.message;
  EXPECT_EQ(none.rounding_steps, 0);
  EXPECT_EQ(none.status, SqpStatus::kLineSearchFailed) << none.message;
  EXPECT_GT(three.kkt_residual, uncapped.kkt_residual);
  EXPECT_GT(none.kkt_residual, three.kkt_residual);
  // The steps move J by its rounding only: the same J* to 1e-12, whatever the cap.
  EXPECT_NEAR(three.cost, uncapped.cost, 1e-12 * uncapped.cost);
  EXPECT_NEAR(none.cost, uncapped.cost, 1e-12 * uncapped.cost);
  // At the default tolerance the default cap is what solves it: without the steps the
  // residual stops above 1e-6.
  const SqpResult default_tolerance =
      solve(SqpOptions{}.tolerance, SqpOptions{}.max_rounding_steps);
  const SqpResult default_tolerance_none = solve(SqpOptions{}.tolerance, 0);
  EXPECT_EQ(default_tolerance.status, SqpStatus::kSolved) << default_tolerance.message;
  EXPECT_GT(default_tolerance.rounding_steps, 0);
  EXPECT_EQ(default_tolerance_none.status, SqpStatus::kLineSearchFailed);
  EXPECT_GT(default_tolerance_none.kkt_residual, SqpOptions{}.tolerance);
}

// SqpOptions::curvature_step is the step the SQP gives the model's curvature (a linear model
// with zero curvature that records it), and the aircraft's curvature differences use it.
TEST(OptimalBound, CurvatureStepIsTheModelsDifferenceStep) {
  class RecordingModel : public LinearStepModel {
   public:
    using LinearStepModel::LinearStepModel;
    bool WeightedCurvature(int, const StateVector&, const ControlVector&, const StateVector&,
                           double relative_step, StageMatrix* curvature) const override {
      steps_seen.push_back(relative_step);
      curvature->setZero();
      return true;
    }
    mutable std::vector<double> steps_seen;
  };
  const RecordingModel model(StateMatrix::Identity(), InputMatrix::Identity());
  const OptimalControlProblem p = SmallProblem();
  SqpOptions options;
  options.curvature_step = 3e-4;
  // From u = 0.5 (the optimum is u = 0): a first QP, a step, a second QP with the curvature.
  const SqpResult r = SolveOptimalControl(
      model, p, std::vector<ControlVector>(p.steps, ControlVector::Constant(0.5)), options);
  ASSERT_EQ(r.status, SqpStatus::kSolved) << r.message;
  ASSERT_GT(r.exact_curvature_iterations, 0);
  ASSERT_EQ(model.steps_seen.size(),
            static_cast<std::size_t>(r.exact_curvature_iterations * p.steps));
  for (double step : model.steps_seen) EXPECT_EQ(step, 3e-4);

  // The aircraft's curvature at the default step agrees with a step 10× larger (truncation
  // ~ h², rounding ~ ε/h: both ≪ 1e-6 relative); at a coarse step (0.05) its truncation shows.
  const testing::TrimStart start;
  const IcingModel ice = testing::TwinOtterIce(3.0);
  const auto [x, u] = OffTrim(start);
  StateVector y;
  y << 0.7, -1.3, 25.0, -4.0, 0.02;
  const AircraftStepModel aircraft(TwinOtter(), ice, 0.1, 1,
                                   std::vector<Gust>(401, Gust{1.2, -0.8}));
  StageMatrix w_default, w_tenfold, w_coarse;
  ASSERT_TRUE(aircraft.WeightedCurvature(400, x, u, y, SqpOptions{}.curvature_step, &w_default));
  ASSERT_TRUE(aircraft.WeightedCurvature(400, x, u, y, 6e-5, &w_tenfold));
  ASSERT_TRUE(aircraft.WeightedCurvature(400, x, u, y, 0.05, &w_coarse));
  const double scale = w_default.lpNorm<Eigen::Infinity>();
  const double tenfold_diff = (w_tenfold - w_default).lpNorm<Eigen::Infinity>();
  const double coarse_diff = (w_coarse - w_default).lpNorm<Eigen::Infinity>();
  std::printf("[ sqp      ] curvature ‖W‖∞ %.6g: step 6e-5 vs 6e-6 differ by %.3g, 0.05 by %.3g\n",
              scale, tenfold_diff, coarse_diff);
  EXPECT_LE(tenfold_diff, 1e-6 * scale);
  EXPECT_GT(coarse_diff, 1e-4 * scale);
}

}  // namespace
}  // namespace icestab
