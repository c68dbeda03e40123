// SPDX-License-Identifier: GPL-3.0-or-later
#include "icestab/model/trim.hpp"

#include <cmath>
#include <numbers>

#include <gtest/gtest.h>

#include "support/test_aircraft.hpp"

namespace icestab {
namespace {

using testing::AircraftFile;
using testing::TwinOtter;
constexpr double kDeg = std::numbers::pi / 180.0;

TEST(Trim, EquationsHoldTheTrimPoint) {
  const TrimResult t = Trim(TwinOtter(), TwinOtter().aero, TrimOptions{});
  ASSERT_EQ(t.status, TrimStatus::kOk) << t.message;
  const StateVector f = LongitudinalDerivative<double>(TwinOtter(), TwinOtter().aero, t.x, t.u);
  EXPECT_LT(f.norm(), 1e-9);
  EXPECT_LT(t.residual, 1e-9);
  EXPECT_EQ(t.x[kQ], 0.0);
  EXPECT_EQ(t.x[kTheta], t.alpha_rad);
  EXPECT_NEAR(std::hypot(t.x[kU], t.x[kW]), 57.303, 1e-9);
}

TEST(Trim, CalibratedDataReproducesPaperTable5) {
  // Paper Table 5: alpha 2.49 deg, delta_e -0.028 rad (issue acceptance: 0.02 deg, 0.0005 rad).
  const TrimResult t = Trim(TwinOtter(), TwinOtter().aero, TrimOptions{});
  EXPECT_NEAR(t.alpha_rad / kDeg, 2.49, 0.02);
  EXPECT_NEAR(t.delta_e_rad, -0.028, 0.0005);
  // twin_otter_params.json checks.trim_recommended_body_axis: delta_t 0.0897 (paper: 0.056,
  // docs/model.md explains the difference).
  EXPECT_NEAR(t.delta_t, 0.0897, 0.0005);
}

TEST(Trim, PublishedInterceptsGiveTheirOwnTrim) {
  // twin_otter_params.json checks.trim_published_intercepts_body_axis: 3.354 deg, -0.0211 rad,
  // delta_t 0.0956.
  const Aircraft ac = LoadAircraft(AircraftFile("twin_otter_published.toml"));
  const TrimResult t = Trim(ac, ac.aero, TrimOptions{});
  ASSERT_EQ(t.status, TrimStatus::kOk);
  EXPECT_NEAR(t.alpha_rad / kDeg, 3.354, 0.005);
  EXPECT_NEAR(t.delta_e_rad, -0.0211, 0.0001);
  EXPECT_NEAR(t.delta_t, 0.0956, 0.0005);
}

TEST(Trim, DensityMattersThroughAltitude) {
  TrimOptions low;
  low.altitude_m = 0.0;
  const TrimResult sea = Trim(TwinOtter(), TwinOtter().aero, low);
  const TrimResult paper = Trim(TwinOtter(), TwinOtter().aero, TrimOptions{});
  ASSERT_EQ(sea.status, TrimStatus::kOk);
  EXPECT_LT(sea.alpha_rad, paper.alpha_rad - 0.5 * kDeg);  // denser air, less alpha
}

TEST(Trim, TooSlowNeedsAlphaBeyondStall) {
  TrimOptions o;
  o.airspeed_mps = 25.0;
  const TrimResult t = Trim(TwinOtter(), TwinOtter().aero, o);
  EXPECT_TRUE(t.status == TrimStatus::kAlphaLimit || t.status == TrimStatus::kNotConverged)
      << ToString(t.status);
  EXPECT_NE(t.message.find("alpha"), std::string::npos) << t.message;
}

TEST(Trim, TooFastNeedsThrottleBeyondOne) {
  TrimOptions o;
  o.airspeed_mps = 250.0;
  const TrimResult t = Trim(TwinOtter(), TwinOtter().aero, o);
  EXPECT_EQ(t.status, TrimStatus::kThrottleLimit) << t.message;
  EXPECT_GT(t.delta_t, 1.0);
  EXPECT_NE(t.message.find("throttle"), std::string::npos);
}

TEST(Trim, LargePitchingMomentNeedsElevatorBeyondLimit) {
  Aircraft ac = TwinOtter();
  ac.aero[Aero::kCm0] = 1.0;  // needs delta_e ~ 1/1.74 rad > 25 deg
  const TrimResult t = Trim(ac, ac.aero, TrimOptions{});
  EXPECT_EQ(t.status, TrimStatus::kElevatorLimit) << t.message;
  EXPECT_NE(t.message.find("elevator"), std::string::npos);
}

TEST(Trim, InvalidOptionsAreBadInput) {
  TrimOptions o;
  o.airspeed_mps = -3.0;
  const TrimResult t = Trim(TwinOtter(), TwinOtter().aero, o);
  EXPECT_EQ(t.status, TrimStatus::kBadInput);
  EXPECT_NE(t.message.find("airspeed"), std::string::npos);
}

}  // namespace
}  // namespace icestab
