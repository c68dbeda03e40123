// SPDX-License-Identifier: GPL-3.0-or-later
#include "icestab/sim/rk4.hpp"

#include <cmath>

#include <Eigen/Core>
#include <gtest/gtest.h>

namespace icestab {
namespace {

// Harmonic oscillator y'' = -y: exact solution cos t, -sin t.
Eigen::Vector2d Integrate(double h, double t_end) {
  Eigen::Vector2d y(1.0, 0.0);
  const int n = static_cast<int>(std::lround(t_end / h));
  auto f = [](double, const Eigen::Vector2d& y) { return Eigen::Vector2d(y[1], -y[0]); };
  for (int k = 0; k < n; ++k) Rk4Step(f, k * h, h, &y);
  return y;
}

TEST(Rk4, ConvergesWithFourthOrder) {
  const double t_end = 10.0;
  const Eigen::Vector2d exact(std::cos(t_end), -std::sin(t_end));
  const double e1 = (Integrate(0.1, t_end) - exact).norm();
  const double e2 = (Integrate(0.05, t_end) - exact).norm();
  // Halving h divides the global error by 2^4 = 16 for a fourth-order method.
  EXPECT_NEAR(e1 / e2, 16.0, 0.5);
}

TEST(Rk4, IsExactForCubicInTime) {
  // y' = 3t^2 + 2t + 1 (time only): RK4 is Simpson's rule, exact for cubics.
  Eigen::Matrix<double, 1, 1> y;
  y << 0.0;
  auto f = [](double t, const Eigen::Matrix<double, 1, 1>&) {
    return Eigen::Matrix<double, 1, 1>(3 * t * t + 2 * t + 1);
  };
  for (int k = 0; k < 7; ++k) Rk4Step(f, k * 0.3, 0.3, &y);
  const double t = 2.1;
  EXPECT_NEAR(y[0], t * t * t + t * t + t, 1e-12);
}

}  // namespace
}  // namespace icestab
