// SPDX-License-Identifier: GPL-3.0-or-later
// Margins recorded by a flight (analysis.margins, docs/margins.md): the loop as flown, broken
// at the plant inputs, checked against the LQR loop K̄(sI − Ā)⁻¹B̄ built independently from
// the recorded true loop (a static-gain composition of the servo-augmented plant), and the
// LQR guarantee (PM ≥ 60°, lower GM ≤ −6 dB per channel) where it applies: Λ = 0 on the
// design model.
#include <cmath>
#include <memory>

#include <gtest/gtest.h>

#include "icestab/control/margins.hpp"
#include "icestab/sim/flight.hpp"
#include "support/test_aircraft.hpp"

namespace icestab {
namespace {

FlightSpec Climb() {
  FlightSpec f;
  f.name = "climb";
  f.aircraft = std::make_shared<const Aircraft>(testing::TwinOtter());
  f.icing.kappa = 3.0;
  f.loop.h_ref_m = 1800.0;
  f.loop.simulation.t_end_s = 30.0;
  f.loop.margins = true;
  f.controller = ArsLqrSpec{};
  return f;
}

// L = K̄_p (sI − Ā_p)⁻¹ B̄_p of the recorded true loop (K̄_p = [K̄, 0] on actuator states).
LoopTransfer LqrLoop(const FrozenRecord& r) {
  const TrueLoop& t = r.true_loop;
  const int n = static_cast<int>(t.Abar_plant.rows());
  const int nk = static_cast<int>(r.design.K.cols());
  Eigen::MatrixXd Dc = Eigen::MatrixXd::Zero(2, n);
  Dc.leftCols(nk) = -r.design.K;
  LoopTransfer loop;
  const Eigen::MatrixXd A = t.Abar_plant, B = t.Bbar_plant;
  EXPECT_EQ(ComposeLoop(A, B, Eigen::MatrixXd::Identity(n, n), Eigen::MatrixXd::Zero(n, 2),
                        Eigen::MatrixXd::Zero(0, 0), Eigen::MatrixXd::Zero(0, n),
                        Eigen::MatrixXd::Zero(2, 0), Dc, &loop),
            MarginStatus::kOk);
  return loop;
}

void ExpectNear(double a, double b, const char* what, double t) {
  if (std::isinf(a) || std::isinf(b)) {
    EXPECT_EQ(a, b) << what << " at t = " << t;
    return;
  }
  EXPECT_NEAR(a, b, 1e-5 * std::max(1.0, std::abs(b))) << what << " at t = " << t;
}

void ExpectRecordedMarginsAreTheLqrLoops(const FlightSpec& f) {
  const FlightResult r = Fly(f);
  ASSERT_EQ(r.status, FlightStatus::kOk) << r.message;
  MarginAnalyzer analyzer;
  ASSERT_GT(r.loop.frozen.size(), 50u);
  for (const FrozenRecord& rec : r.loop.frozen) {
    ASSERT_EQ(rec.margins.status, MarginStatus::kOk) << rec.t;
    const LoopMargins& ref = analyzer.Compute(LqrLoop(rec));
    ASSERT_EQ(ref.status, MarginStatus::kOk);
    // Phase crossovers below 1 mrad/s (periods of hours, loop gains of 10^2 and more) sit at
    // the numerical floor of the crossing test, where the two realizations of the same L(s)
    // resolve them differently (docs/margins.md): the lower gain margins are compared above it.
    auto slow = [](const ChannelMargins& c) { return c.w_gm_low < 1e-3; };
    const bool skip_e = slow(rec.margins.e) || slow(ref.e);
    const bool skip_t = slow(rec.margins.t) || slow(ref.t);
    VisitRecordedMargins(rec.margins, [&](const char* name, double v) {
      const std::string key(name);
      if ((key == "gm_low_db_e" && skip_e) || (key == "gm_low_db_t" && skip_t)) return;
      double expected = 0.0;
      VisitRecordedMargins(ref, [&](const char* n2, double w) {
        if (std::string(n2) == name) expected = w;
      });
      ExpectNear(v, expected, name, rec.t);
    });
  }
}

TEST(FlightMargins, AreTheLqrLoopsMarginsWhenThePlantIsTheDesignModel) {
  ExpectRecordedMarginsAreTheLqrLoops(Climb());
}

TEST(FlightMargins, WithActuatorLagsAreTheFlownLoopsAndSmaller) {
  FlightSpec f = Climb();
  f.plant.actuators.elevator.tau_s = 0.02;
  f.plant.actuators.throttle.tau_s = 1.0;
  ExpectRecordedMarginsAreTheLqrLoops(f);
  const FlightResult lagged = Fly(f);
  const FlightResult ideal = Fly(Climb());
  // A lag at the ~30 rad/s elevator crossover costs phase, hence delay margin.
  EXPECT_LT(lagged.loop.summary.min_delay_margin_s, ideal.loop.summary.min_delay_margin_s);
  EXPECT_LT(lagged.loop.summary.min_pm_deg, ideal.loop.summary.min_pm_deg);
}

TEST(FlightMargins, OfADesignThatModelsTheActuatorsAreItsLqrLoops) {
  FlightSpec f = Climb();
  f.plant.actuators.elevator.tau_s = 0.05;
  f.plant.actuators.throttle.tau_s = 1.0;
  std::get<ArsLqrSpec>(f.controller).design_model.actuators = true;
  ExpectRecordedMarginsAreTheLqrLoops(f);
  // Its loop is the 9-state LQR loop of the plant: the LQR guarantee holds again at Λ = 0,
  // where the design that ignores a 50 ms elevator lag keeps far less phase.
  auto& a = std::get<ArsLqrSpec>(f.controller);
  a.options.lambda.mode = LambdaMode::kFixed;
  a.options.lambda.value = 0.0;
  const FlightResult modeled = Fly(f);
  ASSERT_EQ(modeled.status, FlightStatus::kOk) << modeled.message;
  EXPECT_GE(modeled.loop.summary.min_pm_deg, 60.0 - 1e-6);
  EXPECT_LE(modeled.loop.summary.max_gm_low_db, -6.0 + 1e-6);
  a.design_model.actuators = false;
  const FlightResult ignored = Fly(f);
  EXPECT_LT(ignored.loop.summary.min_pm_deg, 45.0);
}

TEST(FlightMargins, LqrGuaranteeHoldsPerChannelWithLambdaZeroOnTheDesignModel) {
  // Full-state LQR with diagonal R: PM ≥ 60° and a lower gain margin of at least −6 dB per
  // channel, upper gain margin infinite (Lavretsky & Wise, Robust and Adaptive Control, §2.6).
  FlightSpec f = Climb();
  f.loop.simulation.t_end_s = 100.0;
  auto& a = std::get<ArsLqrSpec>(f.controller);
  a.options.lambda.mode = LambdaMode::kFixed;
  a.options.lambda.value = 0.0;
  const FlightResult r = Fly(f);
  ASSERT_EQ(r.status, FlightStatus::kOk) << r.message;
  for (const FrozenRecord& rec : r.loop.frozen) {
    ASSERT_EQ(rec.margins.status, MarginStatus::kOk);
    for (const ChannelMargins* c : {&rec.margins.e, &rec.margins.t}) {
      EXPECT_GE(c->pm_deg, 60.0 - 1e-6) << rec.t;
      EXPECT_LE(c->gm_low_db, -6.0 + 1e-6) << rec.t;
      EXPECT_EQ(c->gm_high_db, std::numeric_limits<double>::infinity()) << rec.t;
    }
  }
  EXPECT_GE(r.loop.summary.min_pm_deg, 60.0 - 1e-6);
  EXPECT_LE(r.loop.summary.max_gm_low_db, -6.0 + 1e-6);
  EXPECT_EQ(r.loop.summary.margin_failures, 0);
}

TEST(FlightMargins, OffByDefaultAndNotRun) {
  FlightSpec f = Climb();
  f.loop.margins = false;
  const FlightResult r = Fly(f);
  EXPECT_EQ(r.loop.frozen.front().margins.status, MarginStatus::kNotRun);
  EXPECT_TRUE(std::isnan(r.loop.summary.min_pm_deg));
}

}  // namespace
}  // namespace icestab
