// SPDX-License-Identifier: GPL-3.0-or-later
#include "icestab/sim/open_loop.hpp"

#include <cmath>

#include <gtest/gtest.h>

#include "icestab/model/trim.hpp"
#include "icestab/sim/record_limits.hpp"
#include "support/test_aircraft.hpp"
#include "support/alloc_counter.hpp"

namespace icestab {
namespace {

using testing::TwinOtter;

struct Fixture {
  TrimResult trim = Trim(TwinOtter(), TwinOtter().aero, TrimOptions{});
  FullState x0 = [this] {
    FullState x;
    x << trim.x, 0.0;
    return x;
  }();
};

IcingSchedule Ice(IcingConfiguration c, double kappa) {
  IcingSchedule s;
  s.configuration = c;
  s.kappa = kappa;
  return s;
}

TEST(OpenLoop, CleanTrimStaysTrimmedFor100s) {
  const Fixture f;
  const IcingModel clean(TwinOtter(), Ice(IcingConfiguration::kNone, 1.0));
  const OpenLoopResult r = SimulateOpenLoop(TwinOtter(), clean, f.x0, f.trim.u, {});
  ASSERT_EQ(r.status, FlightStatus::kOk) << r.message;
  ASSERT_EQ(r.samples.size(), 1001u);
  const TimeSample& end = r.samples.back();
  EXPECT_DOUBLE_EQ(end.t, 100.0);
  EXPECT_NEAR(end.h, 1713.0, 1e-6);
  EXPECT_NEAR(end.V, 57.303, 1e-8);
  EXPECT_NEAR(end.alpha, f.trim.alpha_rad, 1e-10);
  // Level flight: ground distance = V t.
  EXPECT_NEAR(end.x, 57.303 * 100.0, 1e-5);
}

TEST(OpenLoop, IceCostsAltitudeAndMoreIceCostsMore) {
  const Fixture f;
  double previous = 0.0;
  for (double kappa : {1.0, 2.0, 3.0}) {
    const IcingModel ice(TwinOtter(), Ice(IcingConfiguration::kWingAndTail, kappa));
    const OpenLoopResult r = SimulateOpenLoop(TwinOtter(), ice, f.x0, f.trim.u, {});
    ASSERT_EQ(r.status, FlightStatus::kOk);
    const double dh = r.samples.back().h - 1713.0;
    EXPECT_LT(dh, previous - 50.0) << "kappa " << kappa;
    previous = dh;
    EXPECT_DOUBLE_EQ(r.samples.back().ice, 1.0);
    EXPECT_DOUBLE_EQ(r.samples[10].ice, 0.0);  // t = 1 s, ice starts
  }
}

TEST(OpenLoop, ALongRunDoesNotReserveItsWholeRecordUpFront) {
  // Issue 18: t_end = 10^6 s reserved every sample of the run (10^7) before its first step. A
  // run of 10^6 s whose first step is outside the envelope (airspeed floor above the trim's
  // 57 m/s) stops at once: what it reserved is at most the cap.
  const Fixture f;
  const IcingModel clean(TwinOtter(), Ice(IcingConfiguration::kNone, 1.0));
  SimulationOptions o;
  o.t_end_s = 1e6;
  o.min_airspeed_mps = 60.0;
  const OpenLoopResult r = SimulateOpenLoop(TwinOtter(), clean, f.x0, f.trim.u, o);
  EXPECT_EQ(r.status, FlightStatus::kDiverged) << r.message;
  EXPECT_EQ(r.samples.size(), 2u);
  EXPECT_LE(r.samples.capacity(), kMaxReservedRecords);
}

TEST(OpenLoop, StepDoesNotAllocate) {
  const Fixture f;
  const IcingModel ice(TwinOtter(), Ice(IcingConfiguration::kWingAndTail, 3.0));
  FullState x = f.x0;
  const SimulationOptions options;
  std::string why;
  const testing::AllocationScope scope;
  for (int k = 0; k < 1000; ++k) {
    StepHeldControls(TwinOtter(), ice, 0.1 * k, 0.1, f.trim.u, &x);
    ASSERT_EQ(CheckEnvelope(x, options, &why), FlightStatus::kOk);
  }
  EXPECT_EQ(scope.count(), 0u);
}

TEST(OpenLoop, CounterSeesAllocations) {
  // The allocation counter itself must be able to fail.
  const testing::AllocationScope scope;
  std::vector<double> v(100);
  volatile double* sink = v.data();
  (void)sink;
  EXPECT_GE(scope.count(), 1u);
}

TEST(OpenLoop, DivergenceIsAStatusNotACrash) {
  const Fixture f;
  const IcingModel clean(TwinOtter(), Ice(IcingConfiguration::kNone, 1.0));
  // Full nose-down elevator and no throttle: the aircraft leaves its envelope.
  const OpenLoopResult r =
      SimulateOpenLoop(TwinOtter(), clean, f.x0, ControlVector(0.43, 0.0), {});
  EXPECT_NE(r.status, FlightStatus::kOk);
  EXPECT_NE(r.message.find("at t = "), std::string::npos) << r.message;
  EXPECT_LT(r.samples.size(), 1001u);
  EXPECT_GT(r.samples.size(), 1u);
}

TEST(OpenLoop, OptionsValidate) {
  SimulationOptions o;
  EXPECT_EQ(o.Validate(), "");
  o.dt_s = 0.0;
  EXPECT_NE(o.Validate(), "");
  o = {};
  o.t_end_s = 0.01;
  EXPECT_NE(o.Validate().find("t_end"), std::string::npos);
}

}  // namespace
}  // namespace icestab
