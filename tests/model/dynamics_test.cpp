// SPDX-License-Identifier: GPL-3.0-or-later
#include "icestab/model/dynamics.hpp"

#include <algorithm>
#include <cmath>
#include <complex>
#include <vector>

#include <Eigen/Eigenvalues>
#include <gtest/gtest.h>

#include "icestab/model/icing.hpp"
#include "icestab/model/trim.hpp"
#include "support/alloc_counter.hpp"
#include "support/test_aircraft.hpp"

namespace icestab {
namespace {

using testing::TwinOtter;

// Central differences of the double-precision dynamics, independent of the AD code path.
// Step: kFdRelStep * max(1, |z_i|). Truncation error ~ step^2 |f'''| / 6 and rounding error
// ~ eps |f| / step are both ~1e-10 here, so kFdTol = 1e-7 (absolute, on entries that reach
// ~1e2) leaves three orders of margin and still catches any wrong term.
constexpr double kFdRelStep = 1e-5;
constexpr double kFdTol = 1e-7;

void FiniteDifferenceJacobians(const Aircraft& ac, const AeroCoefficients& c, const StateVector& x,
                               const ControlVector& u, StateMatrix* A, InputMatrix* B) {
  for (int j = 0; j < kNumStates; ++j) {
    const double h = kFdRelStep * std::max(1.0, std::abs(x[j]));
    StateVector xp = x, xm = x;
    xp[j] += h;
    xm[j] -= h;
    A->col(j) = (LongitudinalDerivative<double>(ac, c, xp, u) -
                 LongitudinalDerivative<double>(ac, c, xm, u)) / (2 * h);
  }
  for (int j = 0; j < kNumControls; ++j) {
    const double h = kFdRelStep * std::max(1.0, std::abs(u[j]));
    ControlVector up = u, um = u;
    up[j] += h;
    um[j] -= h;
    B->col(j) = (LongitudinalDerivative<double>(ac, c, x, up) -
                 LongitudinalDerivative<double>(ac, c, x, um)) / (2 * h);
  }
}

TrimResult CleanTrim() { return Trim(TwinOtter(), TwinOtter().aero, TrimOptions{}); }

TEST(Dynamics, ExactJacobiansMatchCentralDifferencesAtTrim) {
  const TrimResult t = CleanTrim();
  ASSERT_EQ(t.status, TrimStatus::kOk);
  Linearization lin;
  Linearize(TwinOtter(), TwinOtter().aero, t.x, t.u, &lin);
  StateMatrix A_fd;
  InputMatrix B_fd;
  FiniteDifferenceJacobians(TwinOtter(), TwinOtter().aero, t.x, t.u, &A_fd, &B_fd);
  EXPECT_LT((lin.A - A_fd).cwiseAbs().maxCoeff(), kFdTol) << lin.A << "\n\n" << A_fd;
  EXPECT_LT((lin.B - B_fd).cwiseAbs().maxCoeff(), kFdTol) << lin.B << "\n\n" << B_fd;
  EXPECT_LT((lin.f - LongitudinalDerivative<double>(TwinOtter(), TwinOtter().aero, t.x, t.u))
                .cwiseAbs()
                .maxCoeff(),
            1e-15);
}

TEST(Dynamics, ExactJacobiansMatchCentralDifferencesOffTrimAndIced) {
  IcingSchedule s;
  s.kappa = 3.0;
  const IcingModel icing(TwinOtter(), s);
  const AeroCoefficients iced = icing.At(60.0);
  const StateVector points[] = {
      (StateVector() << 1800.0, 4.0, 0.05, 0.1, 55.0).finished(),
      (StateVector() << 500.0, -3.0, -0.2, -0.15, 70.0).finished(),
      (StateVector() << 3000.0, 8.0, 0.3, 0.25, 45.0).finished(),
  };
  const ControlVector u(-0.1, 0.3);
  for (const StateVector& x : points) {
    Linearization lin;
    Linearize(TwinOtter(), iced, x, u, &lin);
    StateMatrix A_fd;
    InputMatrix B_fd;
    FiniteDifferenceJacobians(TwinOtter(), iced, x, u, &A_fd, &B_fd);
    EXPECT_LT((lin.A - A_fd).cwiseAbs().maxCoeff(), kFdTol) << "x = " << x.transpose();
    EXPECT_LT((lin.B - B_fd).cwiseAbs().maxCoeff(), kFdTol) << "x = " << x.transpose();
  }
}

TEST(Dynamics, AltitudeEntersThroughDensity) {
  const TrimResult t = CleanTrim();
  Linearization lin;
  Linearize(TwinOtter(), TwinOtter().aero, t.x, t.u, &lin);
  // At trim, Z = -mg cos(theta), so dw'/dh = (Z/m) (d rho/dh)/rho < 0 ... nonzero and finite.
  EXPECT_NE(lin.A(kW, kH), 0.0);
  EXPECT_NE(lin.A(kU, kH), 0.0);
  EXPECT_EQ(lin.A(kTheta, kQ), 1.0);
}

TEST(Dynamics, GravityAloneAtZeroAirspeedComponentsIsFreeFall) {
  // Zero thrust and a coefficient set of zeros: only gravity acts, u' = -g sin(theta),
  // w' = g cos(theta) + q u.
  Aircraft ac = TwinOtter();
  AeroCoefficients zero;
  StateVector x;
  x << 1000.0, 1.0, 0.0, 0.3, 50.0;
  const StateVector f = LongitudinalDerivative<double>(ac, zero, x, ControlVector(0.0, 0.0));
  EXPECT_NEAR(f[kU], -kStandardGravity * std::sin(0.3), 1e-12);
  EXPECT_NEAR(f[kW], kStandardGravity * std::cos(0.3), 1e-12);
  EXPECT_EQ(f[kQ], 0.0);
  EXPECT_NEAR(f[kH], 50.0 * std::sin(0.3) - 1.0 * std::cos(0.3), 1e-12);
}

struct Mode {
  double wn;
  double zeta;
};

// Oscillatory modes (Im > 0) of a matrix, sorted by natural frequency.
std::vector<Mode> OscillatoryModes(const StateMatrix& A) {
  Eigen::EigenSolver<StateMatrix> es(A);
  std::vector<Mode> modes;
  for (int i = 0; i < kNumStates; ++i) {
    const std::complex<double> l = es.eigenvalues()[i];
    if (l.imag() > 1e-9) modes.push_back({std::abs(l), -l.real() / std::abs(l)});
  }
  std::sort(modes.begin(), modes.end(), [](Mode a, Mode b) { return a.wn < b.wn; });
  return modes;
}

TEST(Dynamics, CleanTrimHasTextbookShortPeriodAndPhugoid) {
  // Reference: twin_otter_params.json checks.linear_modes_recommended (trim_check.py):
  // short period wn 2.947 rad/s, zeta 0.67; phugoid wn 0.193 rad/s, zeta 0.051. Computed here
  // from a finite-difference linearization, not the AD path under test.
  const TrimResult t = CleanTrim();
  StateMatrix A;
  InputMatrix B;
  FiniteDifferenceJacobians(TwinOtter(), TwinOtter().aero, t.x, t.u, &A, &B);
  const std::vector<Mode> modes = OscillatoryModes(A);
  ASSERT_EQ(modes.size(), 2u);
  EXPECT_NEAR(modes[1].wn, 2.9, 0.1);     // short period
  EXPECT_NEAR(modes[1].zeta, 0.67, 0.02);
  EXPECT_NEAR(modes[0].wn, 0.19, 0.01);   // phugoid
  EXPECT_NEAR(modes[0].zeta, 0.05, 0.01);
}

}  // namespace
}  // namespace icestab

namespace icestab {
namespace {

TEST(Dynamics, LinearizeDoesNotAllocate) {
  // Eigen's atan2 for AutoDiffScalar returns a dynamic-size derivative (a heap allocation);
  // the dynamics use a fixed-size one.
  const TrimResult t = Trim(TwinOtter(), TwinOtter().aero, TrimOptions{});
  Linearization lin;
  const testing::AllocationScope scope;
  for (int i = 0; i < 10; ++i) Linearize(TwinOtter(), TwinOtter().aero, t.x, t.u, &lin);
  EXPECT_EQ(scope.count(), 0u);
}

}  // namespace
}  // namespace icestab
