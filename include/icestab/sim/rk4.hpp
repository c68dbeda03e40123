// SPDX-License-Identifier: GPL-3.0-or-later
#pragma once
/// @file Classical fixed-step fourth-order Runge–Kutta step. Header-only, no allocation for
/// fixed-size Eigen vectors, thread-safe when `f` is.

namespace icestab {

/// One RK4 step of ẏ = f(t, y) from (t, y) to t + h, in place:
///   k1 = f(t, y), k2 = f(t + h/2, y + h/2·k1), k3 = f(t + h/2, y + h/2·k2), k4 = f(t + h, y + h·k3)
///   y ← y + h/6·(k1 + 2k2 + 2k3 + k4).
/// @param f callable (double t, const Vector& y) -> Vector, where Vector is a fixed-size type.
template <typename Vector, typename F>
void Rk4Step(F&& f, double t, double h, Vector* y) {
  const Vector k1 = f(t, *y);
  const Vector k2 = f(t + 0.5 * h, Vector(*y + (0.5 * h) * k1));
  const Vector k3 = f(t + 0.5 * h, Vector(*y + (0.5 * h) * k2));
  const Vector k4 = f(t + h, Vector(*y + h * k3));
  *y += (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
}

/// The same step (the same arithmetic, so the same bits), calling stage(i, t_i, y_i) with each
/// stage's time and state, i = 0 … 3, before f is evaluated there: the points where the
/// variational equation's RK4 step takes its Jacobians (docs/ltv.md).
template <typename Vector, typename F, typename Stage>
void Rk4Step(F&& f, double t, double h, Vector* y, Stage&& stage) {
  stage(0, t, *y);
  const Vector k1 = f(t, *y);
  const Vector y2(*y + (0.5 * h) * k1);
  stage(1, t + 0.5 * h, y2);
  const Vector k2 = f(t + 0.5 * h, y2);
  const Vector y3(*y + (0.5 * h) * k2);
  stage(2, t + 0.5 * h, y3);
  const Vector k3 = f(t + 0.5 * h, y3);
  const Vector y4(*y + h * k3);
  stage(3, t + h, y4);
  const Vector k4 = f(t + h, y4);
  *y += (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
}

}  // namespace icestab
