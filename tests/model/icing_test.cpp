// SPDX-License-Identifier: GPL-3.0-or-later
#include "icestab/model/icing.hpp"

#include <gtest/gtest.h>

#include "support/test_aircraft.hpp"

namespace icestab {
namespace {

using testing::TwinOtter;

IcingSchedule Schedule(IcingConfiguration c, double kappa, IcingLaw law = IcingLaw::kScaled) {
  IcingSchedule s;
  s.configuration = c;
  s.kappa = kappa;
  s.law = law;
  s.start_s = 1.0;
  s.duration_s = 99.0;
  return s;
}

TEST(Icing, FractionRampsFromT1OverDuration) {
  const IcingModel m(TwinOtter(), Schedule(IcingConfiguration::kWingAndTail, 3.0));
  EXPECT_EQ(m.Fraction(0.0), 0.0);
  EXPECT_EQ(m.Fraction(1.0), 0.0);
  EXPECT_DOUBLE_EQ(m.Fraction(50.5), 0.5);
  EXPECT_EQ(m.Fraction(100.0), 1.0);
  EXPECT_EQ(m.Fraction(250.0), 1.0);
}

TEST(Icing, ZeroDurationIsAStepAtT1) {
  IcingSchedule s = Schedule(IcingConfiguration::kWingAndTail, 1.0);
  s.duration_s = 0.0;
  const IcingModel m(TwinOtter(), s);
  EXPECT_EQ(m.Fraction(0.999), 0.0);
  EXPECT_EQ(m.Fraction(1.0), 1.0);
}

TEST(Icing, CleanCoefficientsAtZeroFraction) {
  for (IcingLaw law : {IcingLaw::kScaled, IcingLaw::kLiteral}) {
    const IcingModel m(TwinOtter(), Schedule(IcingConfiguration::kWingAndTail, 3.0, law));
    const AeroCoefficients c = m.At(0.5);
    for (int i = 0; i < kNumAero; ++i) EXPECT_EQ(c.value[i], TwinOtter().aero.value[i]);
  }
}

// Paper Table 6, kappa = 3 row, signed (negative = loss of magnitude): the paper's own numbers.
// Order: CZ0, CZ_alpha, CZ_q, CZ_de, CX0, Cm0, Cm_alpha, Cm_q, Cm_de.
struct Table6Entry {
  Aero coefficient;
  double percent_kappa3;
};
constexpr Table6Entry kTable6Kappa3[] = {
    {Aero::kCZ0, 0.0},      {Aero::kCZalpha, -30.0}, {Aero::kCZq, -4.05},
    {Aero::kCZde, -28.61},  {Aero::kCX0, 153.65},    {Aero::kCm0, 0.0},
    {Aero::kCmalpha, -29.77}, {Aero::kCmq, -10.52},  {Aero::kCmde, -30.0}};
// Table 6 prints two decimals of percent; its kappa = 3 row was made from unrounded kappa = 1
// changes (3 x 9.53 = 28.59 printed 28.61), so the rows agree to 0.025 percentage points.
constexpr double kTable6RoundingPercent = 0.025;

TEST(Icing, ScaledLawReproducesTable6Kappa3Row) {
  const IcingModel m(TwinOtter(), Schedule(IcingConfiguration::kWingAndTail, 3.0));
  const AeroCoefficients iced = m.AtFraction(1.0);
  for (const Table6Entry& e : kTable6Kappa3) {
    const double clean = TwinOtter().aero[e.coefficient];
    const double percent = 100.0 * (iced[e.coefficient] - clean) / clean;
    EXPECT_NEAR(percent, e.percent_kappa3, kTable6RoundingPercent)
        << kAeroNames[static_cast<int>(e.coefficient)];
  }
  // Table 6 leaves CX_alpha, CX_alpha2 unchanged.
  EXPECT_EQ(iced[Aero::kCXalpha], TwinOtter().aero[Aero::kCXalpha]);
  EXPECT_EQ(iced[Aero::kCXalpha2], TwinOtter().aero[Aero::kCXalpha2]);
}

TEST(Icing, ScaledLawAtKappa1GivesTheRoundIcedValuesOfTheSourceData) {
  // twin_otter_params.json icing.paper_table6.implied_iced_values_kappa1: the round values that
  // show Table 6 was computed from this clean set.
  const IcingModel m(TwinOtter(), Schedule(IcingConfiguration::kWingAndTail, 1.0));
  const AeroCoefficients c = m.AtFraction(1.0);
  EXPECT_NEAR(c[Aero::kCZalpha], -5.094, 5e-4);
  EXPECT_NEAR(c[Aero::kCZq], -19.70, 5e-3);
  EXPECT_NEAR(c[Aero::kCZde], -0.550, 5e-4);
  EXPECT_NEAR(c[Aero::kCX0], -0.0738, 5e-5);
  EXPECT_NEAR(c[Aero::kCmalpha], -1.180, 5e-4);
  EXPECT_NEAR(c[Aero::kCmq], -33.00, 5e-3);
  EXPECT_NEAR(c[Aero::kCmde], -1.566, 5e-4);
}

TEST(Icing, LiteralLawTriplesTheIcedValueAtKappa3) {
  // Eq. 21 read literally: C(s = 1) = kappa * C_ice for every affected coefficient.
  const IcingModel m(TwinOtter(), Schedule(IcingConfiguration::kWingAndTail, 3.0,
                                           IcingLaw::kLiteral));
  const AeroCoefficients c = m.AtFraction(1.0);
  const AeroCoefficients& clean = TwinOtter().aero;
  EXPECT_NEAR(c[Aero::kCZalpha], 3.0 * clean[Aero::kCZalpha] * 0.9, 1e-12);
  EXPECT_NEAR(c[Aero::kCX0], 3.0 * clean[Aero::kCX0] * 1.5121, 1e-12);
  EXPECT_EQ(c[Aero::kCZ0], clean[Aero::kCZ0]);  // unaffected (Delta C = 0) stays clean
  EXPECT_NEAR(m.AtFraction(0.5)[Aero::kCmde],
              clean[Aero::kCmde] + 0.5 * (3.0 * 0.9 * clean[Aero::kCmde] - clean[Aero::kCmde]),
              1e-12);
}

TEST(Icing, WingAndTailOnlyUseEtaRefTimesUiucFactors) {
  const IcingModel wing(TwinOtter(), Schedule(IcingConfiguration::kWing, 1.0));
  const IcingModel tail(TwinOtter(), Schedule(IcingConfiguration::kTail, 1.0));
  // twin_otter_params.json uiuc_k_factors, eta_ref = 0.0675.
  EXPECT_NEAR(wing.delta()[Aero::kCX0], 0.0675 * 2.64444, 1e-12);
  EXPECT_NEAR(tail.delta()[Aero::kCmde], 0.0675 * -1.24756, 1e-12);
  EXPECT_NEAR(wing.AtFraction(1.0)[Aero::kCZalpha], -5.66 * (1 - 0.0675 * 0.83259), 1e-12);
}

TEST(Icing, NoneConfigurationIsCleanAtAnyTime) {
  const IcingModel m(TwinOtter(), Schedule(IcingConfiguration::kNone, 3.0, IcingLaw::kLiteral));
  const AeroCoefficients c = m.At(100.0);
  for (int i = 0; i < kNumAero; ++i) EXPECT_EQ(c.value[i], TwinOtter().aero.value[i]);
}

TEST(Icing, KappaOutsidePaperRangeNeedsExtrapolation) {
  IcingSchedule s = Schedule(IcingConfiguration::kWingAndTail, 3.5);
  EXPECT_NE(s.Validate().find("[1, 3]"), std::string::npos);
  s.allow_extrapolation = true;
  EXPECT_EQ(s.Validate(), "");
  s.kappa = 0.5;
  EXPECT_EQ(s.Validate(), "");
  s.allow_extrapolation = false;
  EXPECT_NE(s.Validate(), "");
}

TEST(Icing, ParsesAndPrintsNames) {
  for (const char* name : {"none", "wing", "tail", "wing_and_tail", "wing_and_tail_uiuc"}) {
    ASSERT_TRUE(ParseIcingConfiguration(name).has_value()) << name;
    EXPECT_EQ(ToString(*ParseIcingConfiguration(name)), name);
  }
  EXPECT_FALSE(ParseIcingConfiguration("both").has_value());
  EXPECT_FALSE(ParseIcingLaw("linear").has_value());
}

}  // namespace
}  // namespace icestab
