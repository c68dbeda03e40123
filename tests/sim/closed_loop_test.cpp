// SPDX-License-Identifier: GPL-3.0-or-later
#include "icestab/sim/closed_loop.hpp"

#include <cmath>

#include <gtest/gtest.h>

#include "icestab/model/trim.hpp"
#include "support/alloc_counter.hpp"
#include "support/test_aircraft.hpp"

namespace icestab {
namespace {

using testing::TwinOtter;

IcingModel Ice(double kappa, IcingConfiguration c = IcingConfiguration::kWingAndTail) {
  return testing::TwinOtterIce(kappa, c);
}

struct Plant : testing::TrimStart {
  Linearization clean = [this] {
    Linearization l;
    Linearize(TwinOtter(), TwinOtter().aero, trim.x, trim.u, &l);
    return l;
  }();
};

TEST(ClosedLoop, CleanTrimAtReferenceStaysPut) {
  const Plant s;
  ArsLqrController c(ArsLqrOptions{}, s.clean.A, s.clean.B);
  ClosedLoopOptions o;
  o.h_ref_m = s.trim.x[kH];
  o.u_ref_mps = s.trim.x[kU];
  const ClosedLoopResult r =
      SimulateArsLqr(TwinOtter(), Ice(1.0, IcingConfiguration::kNone), s.x0, s.trim.u, &c, o);
  ASSERT_EQ(r.summary.status, ClosedLoopStatus::kOk) << r.summary.message;
  EXPECT_LT(r.summary.max_abs_h_err_m, 1e-6);
  EXPECT_LT(r.summary.max_abs_u_err_mps, 1e-6);
  EXPECT_LT(r.summary.cost_J, 1e-9);
  EXPECT_EQ(r.summary.n_redesigns, 334);
  EXPECT_EQ(r.samples.size(), 1001u);
  EXPECT_EQ(r.frozen.size(), 334u);
}

TEST(ClosedLoop, ControlsStayWithinLimits) {
  const Plant s;
  ArsLqrOptions a;
  a.weights = PaperClimbWeights();  // aggressive: the elevator reaches its limits
  ArsLqrController c(a, s.clean.A, s.clean.B);
  ClosedLoopOptions o;
  o.h_ref_m = 1900.0;
  o.simulation.t_end_s = 40.0;
  const ClosedLoopResult r = SimulateArsLqr(TwinOtter(), Ice(3.0), s.x0, s.trim.u, &c, o);
  for (const ClosedLoopSample& x : r.samples) {
    ASSERT_LE(x.base.delta_e, TwinOtter().limits.elevator_max_rad);
    ASSERT_GE(x.base.delta_e, TwinOtter().limits.elevator_min_rad);
    ASSERT_LE(x.base.delta_t, 1.0);
    ASSERT_GE(x.base.delta_t, 0.0);
  }
}

TEST(ClosedLoop, RiccatiFailureIsAStatusWithTheRecordSoFar) {
  const Plant s;
  ArsLqrOptions a;
  a.care.max_newton_iterations = 1;
  a.care.max_refinement_iterations = 0;
  a.care.acceptable_residual = 1e-300;  // no solve can pass: every redesign fails
  a.care.residual_tolerance = 1e-300;
  ArsLqrController c(a, s.clean.A, s.clean.B);
  const ClosedLoopResult r = SimulateArsLqr(TwinOtter(), Ice(3.0), s.x0, s.trim.u, &c, {});
  EXPECT_EQ(r.summary.status, ClosedLoopStatus::kRiccatiFailed);
  EXPECT_NE(r.summary.message.find("Riccati"), std::string::npos) << r.summary.message;
  EXPECT_EQ(r.frozen.size(), 1u);  // the failing design is recorded
}

TEST(ClosedLoop, RunAllocatesOnlyItsRecordBuffers) {
  // The number of allocations of a whole run does not depend on its length: steps and
  // redesigns allocate nothing.
  const Plant s;
  std::size_t counts[2];
  const double t_ends[2] = {10.0, 100.0};
  for (int i = 0; i < 2; ++i) {
    ArsLqrController c(ArsLqrOptions{}, s.clean.A, s.clean.B);
    ClosedLoopOptions o;
    o.h_ref_m = 1800.0;
    o.simulation.t_end_s = t_ends[i];
    const testing::AllocationScope scope;
    const ClosedLoopResult r = SimulateArsLqr(TwinOtter(), Ice(3.0), s.x0, s.trim.u, &c, o);
    counts[i] = scope.count();
    ASSERT_EQ(r.summary.status, ClosedLoopStatus::kOk);
  }
  EXPECT_EQ(counts[0], counts[1]);
  EXPECT_LE(counts[1], 8u);
}

TEST(ClosedLoop, SubstepsFollowTheFastestClosedLoopPole) {
  const Plant s;
  ArsLqrController c(ArsLqrOptions{}, s.clean.A, s.clean.B);
  ClosedLoopOptions o;
  o.simulation.t_end_s = 1.0;
  const ClosedLoopResult r = SimulateArsLqr(TwinOtter(), Ice(3.0), s.x0, s.trim.u, &c, o);
  double fastest = 0.0;
  for (const FrozenRecord& f : r.frozen) {
    for (int i = 0; i < f.design.eig_closed.size(); ++i) {
      fastest = std::max(fastest, std::abs(f.design.eig_closed[i]));
    }
  }
  EXPECT_EQ(r.summary.max_substeps_used, static_cast<int>(std::ceil(fastest * 0.1 / 1.0)));
}

TEST(ClosedLoop, OptionsValidate) {
  ClosedLoopOptions o;
  EXPECT_EQ(o.Validate(), "");
  o.steps = 0;
  EXPECT_NE(o.Validate().find("steps"), std::string::npos);
}

}  // namespace
}  // namespace icestab
