// SPDX-License-Identifier: GPL-3.0-or-later
#include "icestab/model/atmosphere.hpp"

#include <gtest/gtest.h>

namespace icestab {
namespace {

// ICAO Standard Atmosphere (Doc 7488) / U.S. Standard Atmosphere 1976, density tabulated by
// geopotential altitude to 5 significant digits. (Tables by geometric altitude differ by up to
// 0.3% at 11 km; icestab's altitude is geopotential, 0.5 m apart at the paper's 1713 m.)
struct IsaRow {
  double h_m;
  double rho;
};
constexpr IsaRow kTable[] = {{0.0, 1.2250},    {1000.0, 1.1117}, {2000.0, 1.0065},
                             {5000.0, 0.73612}, {8000.0, 0.52517}, {11000.0, 0.36392}};
// The table is printed to 5 significant digits.
constexpr double kTableRelTol = 1e-4;

TEST(Atmosphere, DensityMatchesUsStandardAtmosphereTable) {
  for (const IsaRow& row : kTable) {
    EXPECT_NEAR(IsaDensity(row.h_m), row.rho, kTableRelTol * row.rho) << "h = " << row.h_m;
  }
}

TEST(Atmosphere, DensityAtPaperAltitudeMatchesParameterFile) {
  // twin_otter_params.json flight_condition.rho: 1.0359 kg/m^3 at 1713 m.
  EXPECT_NEAR(IsaDensity(1713.0), 1.0359, 5e-5);
}

TEST(Atmosphere, DensityIsIdealGasOfPressureAndTemperature) {
  for (double h : {0.0, 1713.0, 6000.0}) {
    EXPECT_NEAR(IsaDensity(h), IsaPressure(h) / (kAirGasConstant * IsaTemperature(h)), 1e-12);
  }
}

TEST(Atmosphere, DensityGradientIsNegativeAndMatchesFiniteDifference) {
  const double h = 1713.0;
  const double step = 1.0;
  const double fd = (IsaDensity(h + step) - IsaDensity(h - step)) / (2 * step);
  EXPECT_LT(fd, 0.0);
  // d rho / dh = -rho * (g/(R L) - 1) * L / (T0 - L h), analytic.
  const double analytic = -IsaDensity(h) *
                          (kStandardGravity / (kAirGasConstant * kIsaLapseRate) - 1.0) *
                          kIsaLapseRate / IsaTemperature(h);
  EXPECT_NEAR(fd, analytic, 1e-9);
}

}  // namespace
}  // namespace icestab
