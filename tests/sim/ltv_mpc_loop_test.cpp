// SPDX-License-Identifier: GPL-3.0-or-later
// The LTV-MPC loop (include/icestab/sim/ltv_mpc_loop.hpp) through Fly(): it climbs, it respects
// every range and rate limit at every step of the recorded time series, a failing QP is a
// recorded status with the fallback applied, and the steps allocate nothing.
#include "icestab/sim/ltv_mpc_loop.hpp"

#include <cmath>
#include <cstdio>
#include <memory>
#include <numbers>

#include <gtest/gtest.h>

#include "icestab/sim/flight.hpp"
#include "support/alloc_counter.hpp"
#include "support/test_aircraft.hpp"

namespace icestab {
namespace {

using testing::TwinOtter;
constexpr double kDeg = std::numbers::pi / 180.0;

FlightSpec MpcClimb(double kappa, double t_end_s, const Aircraft& ac = TwinOtter()) {
  FlightSpec f;
  f.name = "mpc_climb";
  f.aircraft = std::make_shared<const Aircraft>(ac);
  f.icing.kappa = kappa;
  f.icing.allow_extrapolation = kappa > 3.0;
  f.loop.h_ref_m = 1800.0;
  f.loop.simulation.t_end_s = t_end_s;
  LtvMpcSpec m;  // the full structure with Table 8's cruise weights: the ones that climb with it
  m.design.weights = PaperCruiseWeights();
  m.weights_preset = "paper_cruise";
  f.controller = m;
  return f;
}

// Every recorded step: the commanded controls within the MPC's range limits and their change
// over each step within the rate limits (μ is held over a step, so the change is dt·μ).
void ExpectWithinLimits(const FlightResult& r, const MpcLimits& lim, const char* what) {
  ASSERT_GE(r.loop.samples.size(), 2u) << what;
  double worst_rate[2] = {0.0, 0.0};
  for (std::size_t k = 0; k < r.loop.samples.size(); ++k) {
    const ClosedLoopSample& s = r.loop.samples[k];
    const double cmd[2] = {s.delta_e_cmd, s.delta_t_cmd};
    for (int j = 0; j < 2; ++j) {
      EXPECT_GE(cmd[j], lim.lo[j] - 1e-9) << what << " t = " << s.base.t << " channel " << j;
      EXPECT_LE(cmd[j], lim.hi[j] + 1e-9) << what << " t = " << s.base.t << " channel " << j;
    }
    if (k == 0) continue;
    const ClosedLoopSample& p = r.loop.samples[k - 1];
    const double dt = s.base.t - p.base.t;
    const double rate[2] = {(s.delta_e_cmd - p.delta_e_cmd) / dt,
                            (s.delta_t_cmd - p.delta_t_cmd) / dt};
    for (int j = 0; j < 2; ++j) {
      EXPECT_LE(std::abs(rate[j]), lim.rate[j] * (1.0 + 1e-9) + 1e-12)
          << what << " t = " << s.base.t << " channel " << j;
      worst_rate[j] = std::max(worst_rate[j], std::abs(rate[j]) / lim.rate[j]);
    }
  }
  std::printf("[ measured ] %s: largest |rate|/limit %.6f (elevator), %.6f (throttle)\n", what,
              worst_rate[0], worst_rate[1]);
}

TEST(LtvMpcLoop, ClimbsToTheReferenceWithinTheDefaultLimits) {
  const FlightSpec f = MpcClimb(1.0, 100.0);
  const FlightResult r = Fly(f);
  ASSERT_EQ(r.status, FlightStatus::kOk) << r.message;
  const ClosedLoopSummary& s = r.loop.summary;
  std::printf("[ measured ] J %.4g, final h error %.3g m, u error %.3g m/s, QPs %d, mean %.2f "
              "max %d iterations\n",
              s.cost_J, s.final_h_err_m, s.final_u_err_mps, s.mpc_qp_solves,
              s.mpc_mean_iterations, s.mpc_max_iterations);
  std::printf("[ measured ] h(30 s) = %.1f m\n", r.loop.samples[300].base.h);
  EXPECT_GT(r.loop.samples[300].base.h, 1780.0);  // climbs: ARS-LQR's full climb is at 1797.9
  EXPECT_LT(std::abs(s.final_h_err_m), 1.0);
  EXPECT_LT(std::abs(s.final_u_err_mps), 1.0);
  EXPECT_EQ(s.mpc_qp_solves, 1000);
  EXPECT_EQ(s.mpc_qp_failures, 0);
  EXPECT_EQ(s.n_redesigns, 334);  // N = 3: t = 0, 0.3, ..., 99.9
  EXPECT_GT(s.cost_lqr, 0.0);
  ExpectWithinLimits(r, ResolveMpcLimits({}, TwinOtter().limits), "default limits");
}

// Tight limits (elevator ±5°, throttle rate 0.2/s) at κ = 3 and beyond: every step of every run
// within them.
TEST(LtvMpcLoop, RespectsTightRangeAndRateLimitsAtEveryStep) {
  Aircraft tight = TwinOtter();
  tight.limits.elevator_min_rad = -5.0 * kDeg;
  tight.limits.elevator_max_rad = 5.0 * kDeg;
  for (double kappa : {1.0, 3.0, 4.0}) {
    FlightSpec f = MpcClimb(kappa, 100.0, tight);
    auto& m = std::get<LtvMpcSpec>(f.controller);
    m.options.throttle_rate_limit_per_s = 0.2;
    const FlightResult r = Fly(f);
    EXPECT_TRUE(r.status == FlightStatus::kOk || r.status == FlightStatus::kSaturated)
        << kappa << ": " << r.message;
    const MpcLimits lim = ResolveMpcLimits(m.options, tight.limits);
    EXPECT_EQ(lim.hi[0], 5.0 * kDeg);
    const std::string what = "kappa " + std::to_string(kappa) + " (" + r.message + ")";
    ExpectWithinLimits(r, lim, what.c_str());
  }
}

// One interior-point iteration cannot solve the QP: every move is the fallback's, the run
// ends `mpc_fallback` and says how many, and the fallback respects the limits too.
TEST(LtvMpcLoop, FailingQpsAreARecordedStatusAndTheFallbackKeepsTheLimits) {
  FlightSpec f = MpcClimb(1.0, 20.0);
  auto& m = std::get<LtvMpcSpec>(f.controller);
  m.options.qp.max_iterations = 1;
  m.options.throttle_rate_limit_per_s = 0.2;
  const FlightResult r = Fly(f);
  EXPECT_EQ(r.status, FlightStatus::kMpcFallback) << r.message;
  EXPECT_EQ(ToString(r.status), "mpc_fallback");
  EXPECT_EQ(r.loop.summary.mpc_qp_failures, 200);
  EXPECT_NE(r.message.find("200 of 200 QPs failed"), std::string::npos) << r.message;
  ExpectWithinLimits(r, ResolveMpcLimits(m.options, TwinOtter().limits), "fallback");
}

TEST(LtvMpcLoop, SamplePeriodInSimulationSteps) {
  EXPECT_EQ(MpcSampleSteps(0.1, 0.1), 1);
  EXPECT_EQ(MpcSampleSteps(0.3, 0.1), 3);  // 2.9999999999999996 in doubles
  EXPECT_EQ(MpcSampleSteps(1.0, 0.01), 100);
  EXPECT_EQ(MpcSampleSteps(0.15, 0.1), 0);
  EXPECT_EQ(MpcSampleSteps(0.05, 0.1), 0);  // shorter than a step
  EXPECT_EQ(MpcSampleSteps(0.0, 0.1), 0);
  EXPECT_EQ(MpcSampleSteps(-0.2, 0.1), 0);
  EXPECT_EQ(MpcSampleSteps(std::nan(""), 0.1), 0);
  EXPECT_EQ(MpcSampleSteps(1e300, 0.1), 0);  // no overflow into a count
  EXPECT_EQ(MpcSamplePeriodProblem(0.3, 0.1), "");
  EXPECT_EQ(MpcSamplePeriodProblem(0.15, 0.1),
            "sample_s must be a whole number >= 1 of simulation steps (given 0.15 s at dt = 0.1 s)");
}

TEST(LtvMpcLoop, BadMpcOptionsAreBadInput) {
  FlightSpec f = MpcClimb(1.0, 10.0);
  std::get<LtvMpcSpec>(f.controller).options.sample_s = 0.15;  // 1.5 steps
  FlightResult r = Fly(f);
  EXPECT_EQ(r.status, FlightStatus::kBadInput);
  EXPECT_NE(r.message.find("sample_s"), std::string::npos) << r.message;
  f = MpcClimb(1.0, 10.0);
  std::get<LtvMpcSpec>(f.controller).design.structure = ServoStructure::kSequential;
  EXPECT_EQ(Fly(f).status, FlightStatus::kBadInput);
  f = MpcClimb(1.0, 10.0);
  std::get<LtvMpcSpec>(f.controller).options.elevator_min_rad = 0.5;  // above the ±25° max
  r = Fly(f);
  EXPECT_EQ(r.status, FlightStatus::kBadInput) << r.message;
}

// A sample period of two steps: one QP per two steps, μ held over both.
TEST(LtvMpcLoop, SamplePeriodOfTwoStepsHoldsEachMoveOverTwoSteps) {
  FlightSpec f = MpcClimb(1.0, 20.0);
  std::get<LtvMpcSpec>(f.controller).options.sample_s = 0.2;
  const FlightResult r = Fly(f);
  ASSERT_EQ(r.status, FlightStatus::kOk) << r.message;
  EXPECT_EQ(r.loop.summary.mpc_qp_solves, 100);
  for (std::size_t k = 0; k + 1 < r.loop.samples.size(); k += 2) {
    EXPECT_EQ(r.loop.samples[k].mu_e, r.loop.samples[k + 1].mu_e) << k;
  }
}

// The loop's steps allocate nothing: a run ten times longer (no records) allocates as often.
TEST(LtvMpcLoop, StepsAllocateNothing) {
  auto allocations = [](double t_end) {
    FlightSpec f = MpcClimb(3.0, t_end);
    f.loop.record_time_series = false;
    f.loop.record_frozen = false;
    testing::AllocationScope scope;
    const FlightResult r = Fly(f);
    EXPECT_EQ(r.status, FlightStatus::kOk) << r.message;
    return scope.count();
  };
  const std::size_t short_run = allocations(10.0), long_run = allocations(100.0);
  EXPECT_EQ(long_run, short_run);
}

}  // namespace
}  // namespace icestab
