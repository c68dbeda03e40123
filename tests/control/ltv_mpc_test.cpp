// SPDX-License-Identifier: GPL-3.0-or-later
// LTV-MPC (include/icestab/control/ltv_mpc.hpp): the unconstrained first move against the
// infinite-horizon discrete LQR of ARS-LQR's own design model, limits over the whole plan,
// the fallback, and no allocation.
#include "icestab/control/ltv_mpc.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <ostream>
#include <string>

#include <gtest/gtest.h>

#include "icestab/model/icing.hpp"
#include "icestab/model/trim.hpp"
#include "support/alloc_counter.hpp"
#include "support/test_aircraft.hpp"

// The test binary is linked with --wrap for these SuiteSparse entry points
// (tests/control/CMakeLists.txt): every call the library makes is counted here.
extern "C" {
int __real_ldl_numeric(int, int*, int*, double*, int*, int*, int*, int*, double*, double*, double*,
                       int*, int*, int*, int*);
int __real_amd_order(int, const int*, const int*, int*, double*, double*);
}
namespace {
int g_ldl_numeric_calls = 0;
int g_amd_order_calls = 0;
}  // namespace
extern "C" {
int __wrap_ldl_numeric(int n, int* ap, int* ai, double* ax, int* lp, int* parent, int* lnz, int* li,
                       double* lx, double* d, double* y, int* pattern, int* flag, int* p,
                       int* pinv) {
  ++g_ldl_numeric_calls;
  return __real_ldl_numeric(n, ap, ai, ax, lp, parent, lnz, li, lx, d, y, pattern, flag, p, pinv);
}
int __wrap_amd_order(int n, const int* ap, const int* ai, int* p, double* control, double* info) {
  ++g_amd_order_calls;
  return __real_amd_order(n, ap, ai, p, control, info);
}
}

namespace icestab {

// gtest prints a test's parameter by this (found by argument-dependent lookup).
void PrintTo(QpKktForm form, std::ostream* os) { *os << ToString(form); }

namespace {

using testing::TwinOtter;
constexpr double kDeg = std::numbers::pi / 180.0;

struct LinearizationPoints {
  TrimResult trim;
  Linearization clean, iced;
};

const LinearizationPoints& Points() {
  static const LinearizationPoints s = [] {
    LinearizationPoints q;
    q.trim = Trim(TwinOtter(), TwinOtter().aero, TrimOptions{});
    Linearize(TwinOtter(), TwinOtter().aero, q.trim.x, q.trim.u, &q.clean);
    const IcingModel ice = testing::TwinOtterIce(3.0);
    Linearize(TwinOtter(), ice.AtFraction(1.0), q.trim.x, q.trim.u, &q.iced);
    return q;
  }();
  return s;
}

MpcLimits AircraftLimits(const LtvMpcOptions& o = {}) {
  return ResolveMpcLimits(o, TwinOtter().limits);
}

// A z̄ = [h̃, ũ, ḣ, ẇ, q̇, θ̇, u̇] with no limit in reach: moves of order 1e-4 rad/s.
LoopVector SmallState(double scale) {
  LoopVector z(7);
  z << 0.5, -0.2, 0.05, -0.02, 0.01, 0.003, 0.01;
  return scale * z;
}

// Every test runs with both KKT forms of the QP (docs/qp.md, "KKT forms").
class LtvMpc : public ::testing::TestWithParam<QpKktForm> {
 protected:
  static LtvMpcOptions Options() {
    LtvMpcOptions o;
    o.qp.kkt_form = GetParam();
    return o;
  }
};

INSTANTIATE_TEST_SUITE_P(QpForms, LtvMpc,
                         ::testing::Values(QpKktForm::kAugmented, QpKktForm::kNormalEquations,
                                           QpKktForm::kCondensed),
                         [](const ::testing::TestParamInfo<QpKktForm>& info) {
                           return std::string(ToString(info.param));
                         });

// With no active constraint the MPC's first move is −K_d z̄, K_d the infinite-horizon discrete
// LQR gain of ARS-LQR's servo model and degree of stability Λ (taken from an ARS-LQR design at
// the same linearization, discretized with its Λ and solved here). Λ = 0 at the clean trim,
// > 0 at the iced linearization.
TEST_P(LtvMpc, UnconstrainedFirstMoveIsTheDiscreteLqrMove) {
  for (const ServoWeights& w : {PaperCruiseWeights(), PaperClimbWeights()}) {
    ArsLqrOptions design;
    design.weights = w;
    const LinearizationPoints& p = Points();
    for (const Linearization* lin : {&p.clean, &p.iced}) {
      ArsLqrController ars(design, p.clean.A, p.clean.B);
      ASSERT_TRUE(ars.Redesign(lin->A, lin->B));
      DiscreteLqrModel d;
      ASSERT_TRUE(DiscretizeLqr(ars.design(0).Abar, ars.design(0).Bbar, ars.design(0).Q,
                                ars.design(0).R, 0.1, &d, ars.design(0).lambda));
      DareSolver dare;
      ASSERT_TRUE(dare.Solve(d).ok());
      LtvMpcController mpc(Options(), design, p.clean.A, p.clean.B, AircraftLimits(), 0.1);
      ASSERT_TRUE(mpc.Redesign(lin->A, lin->B)) << mpc.failure();
      for (double scale : {1e-3, 1e-2}) {
        const LoopVector z = SmallState(scale);
        const Eigen::Vector2d lqr = -(dare.result().K * z);
        const MpcMove& m = mpc.Move(z, p.trim.u);
        ASSERT_EQ(m.source, MpcMoveSource::kQp) << ToString(m.qp_status);
        EXPECT_EQ(mpc.qp_result().kkt_form, GetParam());
        EXPECT_LE((m.mu - lqr).norm(), 1e-7 * lqr.norm()) << scale;
        std::printf("[ measured ] |mu - (-K_d z)| / |K_d z| = %.2e (%d QP iterations)\n",
                    (m.mu - lqr).norm() / lqr.norm(), m.qp_iterations);
        // and no limit was active: the plan is strictly inside every bound
        EXPECT_LT(m.mu.cwiseAbs().maxCoeff(), 0.5 * mpc.limits().rate[1]);
      }
    }
  }
}

// A large error drives the moves to the rate limits; every move of the plan is within the rate
// limits, and every commanded control of the plan within its range.
TEST_P(LtvMpc, ConstrainedPlanRespectsEveryRangeAndRateLimit) {
  LtvMpcOptions o = Options();
  o.elevator_min_rad = -3.0 * kDeg;  // the trim is at -1.6 deg
  o.elevator_max_rad = 1.0 * kDeg;
  o.throttle_rate_limit_per_s = 0.05;
  ArsLqrOptions design;
  design.weights = PaperClimbWeights();
  const LinearizationPoints& p = Points();
  const MpcLimits lim = AircraftLimits(o);
  LtvMpcController mpc(o, design, p.clean.A, p.clean.B, lim, 0.1);
  ASSERT_TRUE(mpc.Redesign(p.iced.A, p.iced.B));
  LoopVector z(7);
  z << -87.0, -3.0, 0.0, 2.0, 0.05, 0.02, -0.5;  // 87 m below the reference, slow
  const MpcMove& m = mpc.Move(z, p.trim.u);
  ASSERT_EQ(m.source, MpcMoveSource::kQp) << ToString(m.qp_status);
  const QpResult& r = mpc.qp_result();
  const int nx = mpc.n_servo() + 2, nu = 2;
  bool some_rate_active = false, some_range_active = false;
  ASSERT_GT(mpc.lambda(), 0.0);  // the QP's variables are scaled by e^{ΛkT}
  // The condensed form's z is μ̃ alone: its δ̃ rolled out, δ̃_{k+1} = e^{ΛT}(δ̃_k + T·μ̃_k).
  const bool condensed = GetParam() == QpKktForm::kCondensed;
  Eigen::Vector2d rolled = p.trim.u;
  for (int k = 0; k < o.horizon_steps; ++k) {
    const double unscale_u = std::exp(-mpc.lambda() * 0.1 * k);
    const double unscale_x = std::exp(-mpc.lambda() * 0.1 * (k + 1));
    for (int j = 0; j < nu; ++j) {
      const double mu_scaled = r.z[condensed ? k * nu + j : MpcInputIndex(k, nx, nu) + j];
      rolled[j] = std::exp(mpc.lambda() * 0.1) * (rolled[j] + 0.1 * mu_scaled);
      const double mu = unscale_u * mu_scaled;
      EXPECT_LE(std::abs(mu), lim.rate[j] * (1 + 1e-9)) << k << " " << j;
      some_rate_active = some_rate_active || std::abs(mu) > lim.rate[j] * (1 - 1e-6);
      const double delta =
          unscale_x * (condensed ? rolled[j]
                                 : r.z[MpcStateIndex(k + 1, nx, nu) + mpc.n_servo() + j]);
      EXPECT_GE(delta, lim.lo[j] - 1e-9) << k << " " << j;
      EXPECT_LE(delta, lim.hi[j] + 1e-9) << k << " " << j;
      some_range_active = some_range_active || delta > lim.hi[j] - 1e-6 || delta < lim.lo[j] + 1e-6;
    }
  }
  EXPECT_TRUE(some_rate_active);  // the case is meant to be constrained
  EXPECT_TRUE(some_range_active);
  // The LQR move would leave the elevator range within the sample and break the throttle rate.
  Eigen::Vector2d kz;
  kz.noalias() = mpc.gain() * z;
  std::printf("[ measured ] LQR move %g rad/s, %g 1/s; MPC %g, %g\n", -kz[0], -kz[1], m.mu[0],
              m.mu[1]);
  const double lqr_next = p.trim.u[0] - 0.1 * kz[0];
  EXPECT_TRUE(lqr_next > lim.hi[0] || lqr_next < lim.lo[0]) << lqr_next;
  EXPECT_GT(std::abs(kz[1]), lim.rate[1]);
}

// A QP that does not solve (one iteration allowed) is reported and replaced by the clipped
// discrete LQR move.
TEST_P(LtvMpc, FailedQpFallsBackToTheClippedLqrMove) {
  LtvMpcOptions o = Options();
  o.qp.max_iterations = 1;
  ArsLqrOptions design;
  design.weights = PaperClimbWeights();
  const LinearizationPoints& p = Points();
  const MpcLimits lim = AircraftLimits(o);
  LtvMpcController mpc(o, design, p.clean.A, p.clean.B, lim, 0.1);
  ASSERT_TRUE(mpc.Redesign(p.clean.A, p.clean.B));
  LoopVector z(7);
  z << -87.0, -3.0, 0.0, 2.0, 0.05, 0.02, -0.5;
  const MpcMove& m = mpc.Move(z, p.trim.u);
  EXPECT_EQ(m.source, MpcMoveSource::kFallbackLqr);
  EXPECT_EQ(m.qp_status, QpStatus::kMaxIterations);
  const Eigen::Vector2d lqr = -(mpc.gain() * z);
  for (int j = 0; j < 2; ++j) {
    const double lo = std::max(-lim.rate[j], (lim.lo[j] - p.trim.u[j]) / 0.1);
    const double hi = std::min(lim.rate[j], (lim.hi[j] - p.trim.u[j]) / 0.1);
    EXPECT_EQ(m.mu[j], std::clamp(lqr[j], lo, hi)) << j;
  }
}

TEST_P(LtvMpc, RedesignAndMoveAllocateNothingAfterTheFirstMove) {
  ArsLqrOptions design;
  design.weights = PaperClimbWeights();
  const LinearizationPoints& p = Points();
  LtvMpcController mpc(Options(), design, p.clean.A, p.clean.B, AircraftLimits(), 0.1);
  ASSERT_TRUE(mpc.Redesign(p.clean.A, p.clean.B));
  mpc.Move(SmallState(1e-2), p.trim.u);
  std::size_t allocations = 0;
  int solved = 0;
  {
    testing::AllocationScope scope;
    for (int k = 0; k < 6; ++k) {
      const Linearization& lin = k % 2 ? p.iced : p.clean;
      const bool ok = mpc.Redesign(lin.A, lin.B);
      const MpcMove& m = mpc.Move(SmallState(1e-2 * (k + 1)), p.trim.u);
      solved += ok && m.source == MpcMoveSource::kQp ? 1 : 0;
    }
    allocations = scope.count();
  }
  EXPECT_EQ(solved, 6);
  EXPECT_EQ(allocations, 0u);
  EXPECT_EQ(mpc.qp_result().factorizations.symbolic, 0);  // one pattern for the run
}

// Every KKT factorization of every form the LTV-MPC's QPs use is a SuiteSparse call: the
// wrapped ldl_numeric counts what QpResult reports, over redesigns and moves, and the pattern
// is ordered by AMD once.
TEST_P(LtvMpc, KktFactorizationsAreSuiteSparseCalls) {
  ArsLqrOptions design;
  design.weights = PaperClimbWeights();
  const LinearizationPoints& p = Points();
  LtvMpcController mpc(Options(), design, p.clean.A, p.clean.B, AircraftLimits(), 0.1);
  g_ldl_numeric_calls = g_amd_order_calls = 0;
  int reported = 0, iterations = 0;
  for (int k = 0; k < 6; ++k) {
    const Linearization& lin = k % 2 ? p.iced : p.clean;
    ASSERT_TRUE(mpc.Redesign(lin.A, lin.B));
    const MpcMove& m = mpc.Move(SmallState(1e-2 * (k + 1)), p.trim.u);
    ASSERT_EQ(m.source, MpcMoveSource::kQp);
    EXPECT_EQ(mpc.qp_result().kkt_form, GetParam());
    reported += mpc.qp_result().factorizations.numeric;
    iterations += mpc.qp_result().iterations;
  }
  EXPECT_EQ(g_amd_order_calls, 1);  // one pattern for the run
  EXPECT_EQ(g_ldl_numeric_calls, reported);
  EXPECT_GE(reported, iterations);  // at least one per iteration
  EXPECT_GT(iterations, 0);
}

TEST_P(LtvMpc, OptionsAndLimitsAreValidated) {
  LtvMpcOptions o;
  EXPECT_EQ(o.Validate(), "");
  o.horizon_steps = 0;
  EXPECT_NE(o.Validate(), "");
  o = {};
  o.elevator_min_rad = 0.1;
  o.elevator_max_rad = -0.1;
  EXPECT_NE(o.Validate(), "");
  o = {};
  o.throttle_rate_limit_per_s = 0.0;
  EXPECT_NE(o.Validate(), "");
  const MpcLimits l = AircraftLimits();
  EXPECT_EQ(l.lo[0], TwinOtter().limits.elevator_min_rad);
  EXPECT_EQ(l.hi[1], TwinOtter().limits.throttle_max);
  ArsLqrOptions seq;
  seq.structure = ServoStructure::kSequential;
  const LinearizationPoints& p = Points();
  EXPECT_THROW(LtvMpcController({}, seq, p.clean.A, p.clean.B, l, 0.1), std::invalid_argument);
}

}  // namespace
}  // namespace icestab
