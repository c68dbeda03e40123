// SPDX-License-Identifier: GPL-3.0-or-later
// The AN-NDI loop on the nonlinear aircraft: plain NDI on the clean aircraft, the first-order
// velocity dynamics the inversion imposes, the RBF's estimate of the icing disturbance, the
// comparison metrics recomputed from the recorded time series, and no allocation per step;
// the sampled loop's margins (docs/controller.md, "AN-NDI margins"): the held law's Jacobian
// against central differences, the loop's one-step map against an RK4 integration of the
// linearized plant and observer, and the records of a flight with margins.
#include "icestab/sim/an_ndi_loop.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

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

using Start = testing::TrimStart;

TEST(AnNdiLoop, WithoutIceOrEstimateItIsPlainNdiAndTracksAnAltitudeStep) {
  const Start s;
  AnNdiOptions c;
  c.adapt = false;  // d̂ ≡ 0
  ClosedLoopOptions o;
  o.h_ref_m = s.trim.x[kH] + 20.0;
  o.u_ref_mps = s.trim.x[kU];
  const AnNdiResult r = SimulateAnNdi(TwinOtter(), Ice(1.0, IcingConfiguration::kNone), s.x0,
                                      s.trim.u, c, o);
  ASSERT_EQ(r.loop.summary.status, FlightStatus::kOk) << r.loop.summary.message;
  const ClosedLoopSummary& m = r.loop.summary;
  // The observer's model is the plant: its error stays at rounding level, so Eq. 31 is the
  // nominal inversion ẋ = ẋ_d − k_b(x − x_d) of the cascade.
  for (double e : m.max_observer_error) EXPECT_LT(e, 1e-9);
  EXPECT_EQ(m.max_weight_norm, 0.0);
  for (const AnNdiDiagnostic& d : r.diagnostics) ASSERT_EQ(d.d_hat, ChannelVector::Zero());
  // ḣ_cmd = k_h·e_h with k_h = 0.05/s: about e^-5 of the step is left at 100 s, plus the lag
  // of the pitch loops.
  EXPECT_LT(std::abs(m.final_h_err_m), 0.5);
  EXPECT_LT(m.max_climb_rate_mps, 0.05 * 20.0 + 0.1);
  EXPECT_LT(m.max_abs_u_err_mps, 0.05);
  EXPECT_EQ(m.saturated_steps, 0);
}

TEST(AnNdiLoop, VelocityChannelFollowsTheImposedFirstOrderDynamics) {
  // With x_a = x (no uncertainty) Eq. 31 imposes u̇ = k_u·(u_ref − u) − k_b·(u − u_ref) at each
  // sample; held over a step of dt the error shrinks by (1 − (k_u + k_b)·dt) per step to first
  // order. u_ref 0.5 m/s above the trim.
  const Start s;
  AnNdiOptions c;
  c.k_u = 0.5;
  c.adapt = false;
  ClosedLoopOptions o;
  o.h_ref_m = s.trim.x[kH];
  o.u_ref_mps = s.trim.x[kU] + 0.5;
  o.simulation.t_end_s = 4.0;
  const AnNdiResult r = SimulateAnNdi(TwinOtter(), Ice(1.0, IcingConfiguration::kNone), s.x0,
                                      s.trim.u, c, o);
  ASSERT_EQ(r.loop.summary.status, FlightStatus::kOk) << r.loop.summary.message;
  for (int k : {10, 20, 40}) {
    const double rate = c.k_u + c.k_b[kChannelU];
    const double expected = -0.5 * std::pow(1.0 - rate * o.simulation.dt_s, k);
    const double got = r.loop.samples[static_cast<std::size_t>(k)].base.u - o.u_ref_mps;
    EXPECT_NEAR(got, expected, 0.015 * std::abs(expected)) << "step " << k;
  }
}

TEST(AnNdiLoop, RbfLearnsTheIcingDisturbanceOfTheVelocityChannel) {
  // Paper Fig. 10: the estimated dynamics follow the actual ones. Cruise at κ = 3: by the end
  // the network's d̂_u is within 10% of the true icing term of u̇ (F_iced − F_clean).
  const Start s;
  ClosedLoopOptions o;
  o.h_ref_m = s.trim.x[kH];
  const AnNdiResult r =
      SimulateAnNdi(TwinOtter(), Ice(3.0), s.x0, s.trim.u, PaperCruiseAnNdi(), o);
  ASSERT_EQ(r.loop.summary.status, FlightStatus::kOk) << r.loop.summary.message;
  const AnNdiDiagnostic& end = r.diagnostics.back();
  EXPECT_GT(std::abs(end.d_true[kChannelU]), 0.5);  // the ice matters: > 0.5 m/s²
  EXPECT_NEAR(end.d_hat[kChannelU], end.d_true[kChannelU], 0.1 * std::abs(end.d_true[kChannelU]));
  EXPECT_GT(r.loop.summary.max_weight_norm, 0.0);
}

// The comparison metrics from the recorded samples, independently of the accumulator.
void ExpectMetricsMatchSamples(const std::vector<ClosedLoopSample>& samples,
                               const ControlVector& u_before, double h_ref, double alpha_trim,
                               const ComparisonMetrics& m) {
  const double dt = samples[1].base.t - samples[0].base.t;
  double iae_h = 0, effort_e = 0, tv_t = 0, alpha_dev = 0;
  int sign_changes = 0, last_sign = 0;
  double prev_e = u_before[0], prev_t = u_before[1];
  for (std::size_t k = 0; k < samples.size(); ++k) {
    const TimeSample& b = samples[k].base;
    if (k > 0) iae_h += dt * std::abs(b.h - h_ref);
    effort_e += (b.delta_e - prev_e) * (b.delta_e - prev_e) / dt;
    tv_t += std::abs(b.delta_t - prev_t);
    prev_e = b.delta_e;
    prev_t = b.delta_t;
    if (std::abs(b.q) > 1e-4) {
      const int sign = b.q > 0 ? 1 : -1;
      if (last_sign != 0 && sign != last_sign) ++sign_changes;
      last_sign = sign;
    }
    alpha_dev = std::max(alpha_dev, std::abs(b.alpha - alpha_trim) * 180.0 / std::numbers::pi);
  }
  EXPECT_NEAR(m.iae_h, iae_h, 1e-9 * iae_h);
  EXPECT_NEAR(m.effort_e, effort_e, 1e-9 * effort_e + 1e-15);
  EXPECT_NEAR(m.tv_t, tv_t, 1e-9 * tv_t + 1e-15);
  EXPECT_EQ(m.q_sign_changes, sign_changes);
  EXPECT_NEAR(m.max_alpha_dev_deg, alpha_dev, 1e-9);
}

TEST(AnNdiLoop, ComparisonMetricsAgreeWithTheRecordedTimeSeries) {
  const Start s;
  ClosedLoopOptions o;
  o.h_ref_m = 1800.0;
  o.alpha_trim_rad = s.trim.alpha_rad;
  const AnNdiResult r = SimulateAnNdi(TwinOtter(), Ice(3.0), s.x0, s.trim.u, AnNdiOptions{}, o);
  ASSERT_EQ(r.loop.summary.status, FlightStatus::kOk) << r.loop.summary.message;
  ASSERT_EQ(r.loop.samples.size(), 1001u);
  ExpectMetricsMatchSamples(r.loop.samples, s.trim.u, o.h_ref_m, s.trim.alpha_rad,
                            r.loop.summary.metrics);
  EXPECT_GT(r.loop.summary.metrics.q_sign_changes, 0);

  // The same definitions on an ARS-LQR run.
  Linearization clean;
  Linearize(TwinOtter(), TwinOtter().aero, s.trim.x, s.trim.u, &clean);
  ArsLqrController lqr(ArsLqrOptions{}, clean.A, clean.B);
  const ClosedLoopResult q = SimulateArsLqr(TwinOtter(), Ice(3.0), s.x0, s.trim.u, &lqr, o);
  ASSERT_EQ(q.summary.status, FlightStatus::kOk) << q.summary.message;
  ExpectMetricsMatchSamples(q.samples, s.trim.u, o.h_ref_m, s.trim.alpha_rad, q.summary.metrics);
}

TEST(AnNdiLoop, RunAllocatesOnlyItsRecordBuffers) {
  const Start s;
  std::size_t counts[2];
  const double t_ends[2] = {10.0, 100.0};
  for (int i = 0; i < 2; ++i) {
    ClosedLoopOptions o;
    o.h_ref_m = 1800.0;
    o.simulation.t_end_s = t_ends[i];
    const testing::AllocationScope scope;
    const AnNdiResult r = SimulateAnNdi(TwinOtter(), Ice(3.0), s.x0, s.trim.u, AnNdiOptions{}, o);
    counts[i] = scope.count();
    ASSERT_EQ(r.loop.summary.status, FlightStatus::kOk);
  }
  EXPECT_EQ(counts[0], counts[1]);
  EXPECT_LE(counts[1], 8u);
}

// A controller some samples into an iced climb, with weights that make d̂ depend on x and on
// u_prev (the Φ path of the law): returns the measured state and previous controls of its
// last sample.
struct SampledController {
  Start s;
  AnNdiController ctl{TwinOtter(), AnNdiOptions{}, s.trim.x};
  StateVector x;
  ControlVector u_prev;
  double h_ref = 0.0;
  SampledController() {
    h_ref = s.trim.x[kH] + 300.0;
    ControlVector u = s.trim.u;
    for (int k = 0; k < 6; ++k) {
      x = s.trim.x;
      x[kW] += 0.2 * k;
      x[kQ] += 0.004 * std::sin(k);
      x[kU] -= 0.1 * k;
      ctl.state().x_a = ChannelVector(x[kU] - 0.05, x[kW] + 0.1, x[kQ] - 0.002);
      u_prev = u;
      EXPECT_TRUE(ctl.Sample(x, u_prev, h_ref, s.trim.x[kU], &u)) << ctl.failure();
    }
    for (int i = 0; i < kRbfUnits; ++i) {
      for (int c = 0; c < kNdiChannels; ++c) ctl.state().w(i, c) = 0.3 * (i + 1) - 0.2 * c;
    }
  }
};

TEST(AnNdiMargins, HeldLawJacobianMatchesCentralDifferences) {
  SampledController sc;
  const AnNdiController& ctl = sc.ctl;
  const double u_ref = sc.s.trim.x[kU];
  const ChannelVector x_a = ctl.state().x_a;
  AnNdiLawJacobian J;
  ASSERT_TRUE(ctl.LawJacobian(sc.x, x_a, sc.u_prev, sc.h_ref, u_ref, &J));
  ASSERT_FALSE(J.saturated[0] || J.saturated[1]);
  ControlVector u0;
  ASSERT_TRUE(ctl.Law(sc.x, x_a, sc.u_prev, sc.h_ref, u_ref, &u0));
  EXPECT_EQ(J.u, u0);
  // Fourth-order central differences of Law, step 1e-7 of each argument's scale: Φ's
  // z-scores magnify θ by 1/std = 1e4 (its floor; θ has not moved), so a narrow unit's
  // Gaussian varies on 1e-5 rad; truncation O(h⁴) and rounding O(ε/h) both stay below 1e-7
  // relative. Tolerance 1e-6 of the row's largest entry.
  constexpr double kFdTol = 1e-6;
  Eigen::Matrix<double, 2, 10> fd, ad;
  ad << J.K_x, J.K_a, J.K_u;
  for (int k = 0; k < 10; ++k) {
    StateVector x = sc.x;
    ChannelVector a = x_a;
    ControlVector up = sc.u_prev;
    double* v = k < 5 ? &x[k] : k < 8 ? &a[k - 5] : &up[k - 8];
    const double h = 1e-7 * std::max(1.0, std::abs(*v));
    const double v0 = *v;
    ControlVector f[4];
    const double offsets[4] = {-2.0, -1.0, 1.0, 2.0};
    for (int i = 0; i < 4; ++i) {
      *v = v0 + offsets[i] * h;
      ASSERT_TRUE(ctl.Law(x, a, up, sc.h_ref, u_ref, &f[i]));
    }
    fd.col(k) = (f[0] - 8.0 * f[1] + 8.0 * f[2] - f[3]) / (12.0 * h);
  }
  for (int r = 0; r < 2; ++r) {
    const double scale = ad.row(r).cwiseAbs().maxCoeff();
    ASSERT_GT(scale, 0.0);
    EXPECT_LT((ad.row(r) - fd.row(r)).cwiseAbs().maxCoeff(), kFdTol * scale)
        << "row " << r << "\nAD " << ad.row(r) << "\nFD " << fd.row(r);
  }
  // ∂u/∂d̂ at fixed Φ: moving Ŵ_i by ε·Φ/‖Φ‖² moves d̂_i by ε and nothing else.
  AnNdiController moved = ctl;
  const RbfFeatures phi = J.phi;
  ASSERT_GT(phi.squaredNorm(), 0.0);
  for (int i = 0; i < kNdiChannels; ++i) {
    const double eps = 1e-6;
    ControlVector plus, minus;
    moved.state().w.col(i) = ctl.state().w.col(i) + (eps / phi.squaredNorm()) * phi;
    ASSERT_TRUE(moved.Law(sc.x, x_a, sc.u_prev, sc.h_ref, u_ref, &plus));
    moved.state().w.col(i) = ctl.state().w.col(i) - (eps / phi.squaredNorm()) * phi;
    ASSERT_TRUE(moved.Law(sc.x, x_a, sc.u_prev, sc.h_ref, u_ref, &minus));
    moved.state().w.col(i) = ctl.state().w.col(i);
    const ControlVector fd_d = (plus - minus) / (2.0 * eps);  // Law is linear in d̂
    EXPECT_LT((J.K_d.col(i) - fd_d).cwiseAbs().maxCoeff(), 1e-7 * J.K_d.cwiseAbs().maxCoeff())
        << "channel " << i << ": " << J.K_d.col(i).transpose() << " vs " << fd_d.transpose();
  }
  // The Φ path is there: u depends on u_prev (which only Φ reads).
  EXPECT_GT(J.K_u.cwiseAbs().maxCoeff(), 1e-6 * ad.cwiseAbs().maxCoeff());
}

TEST(AnNdiMargins, HeldLawAtTheSampleIsWhatTheSampleCommanded) {
  const Start s;
  AnNdiController ctl(TwinOtter(), AnNdiOptions{}, s.trim.x);
  StateVector x = s.trim.x;
  x[kW] += 0.5;
  x[kH] -= 10.0;
  ctl.state().w.setConstant(0.7);
  ControlVector u, held;
  ASSERT_TRUE(ctl.Sample(x, s.trim.u, s.trim.x[kH], s.trim.x[kU], &u));
  ASSERT_TRUE(ctl.Law(x, ctl.state().x_a, s.trim.u, s.trim.x[kH], s.trim.x[kU], &held));
  EXPECT_NEAR((held - u).norm(), 0.0, 1e-14);
}

TEST(AnNdiMargins, SampledLoopStepsLikeTheIntegratedLinearization) {
  // The closed loop of AnNdiSampledLoop (v = u_c: Ad + Bd·K) against one period of the
  // continuous linearization integrated by RK4 with 2000 sub-steps from each unit state, the
  // command held: plant ẋ = A x + B a, an elevator lag ȧ = (u_c − a)/τ, on the u̇ and q̇
  // channels the observer ẋ_a = N_A x + N_B u_c + d̂ + k_a(x_i − x_a) and the estimate
  // ḋ = γP‖Φ‖²(x_i − x_a) − γσd̂, and u_prev ← u_c; with the weights held, no estimate states.
  SampledController sc;
  const AnNdiController& ctl = sc.ctl;
  AnNdiLawJacobian J;
  ASSERT_TRUE(ctl.LawJacobian(sc.x, ctl.state().x_a, sc.u_prev, sc.h_ref, sc.s.trim.x[kU], &J));
  ASSERT_GT(J.phi.squaredNorm(), 1e-3);
  Linearization plant, nominal;
  Linearize(TwinOtter(), testing::TwinOtterIce(3.0).At(50.0), sc.x, J.u, &plant);
  Linearize(TwinOtter(), TwinOtter().aero, sc.x, J.u, &nominal);
  const std::array<double, kNumControls> tau = {0.05, 0.0};  // an elevator lag only
  const double T = 0.1;
  const AnNdiOptions& o = ctl.options();
  for (const bool linearized : {true, false}) {
    LoopTransfer L;
    ASSERT_EQ(AnNdiSampledLoop(plant, nominal, J, o, tau, T, &L,
                               linearized ? AnNdiAdaptation::kLinearized : AnNdiAdaptation::kHeld),
              MarginStatus::kOk);
    const int n = linearized ? 12 : 10;  // [x (5); a_e; x_a (u, q); d̂ (u, q); u_prev (2)]
    ASSERT_EQ(L.A.rows(), n);
    const int id = 8, ip = linearized ? 10 : 8;
    const Eigen::MatrixXd closed =
        Eigen::MatrixXd(L.A) - Eigen::MatrixXd(L.B) * Eigen::MatrixXd(L.C);
    const int ch[2] = {kChannelU, kChannelQ};
    auto command = [&](const Eigen::VectorXd& xi) {
      Eigen::Vector2d u = J.K_x * xi.head(5) + J.K_u * xi.segment(ip, 2);
      for (int r = 0; r < 2; ++r) {
        u += J.K_a.col(ch[r]) * xi[6 + r];
        if (linearized) u += J.K_d.col(ch[r]) * xi[id + r];
      }
      return u;
    };
    Eigen::MatrixXd stepped(n, n);
    for (int c = 0; c < n; ++c) {
      Eigen::VectorXd xi = Eigen::VectorXd::Unit(n, c);
      const Eigen::Vector2d uc = command(xi);
      auto field = [&](const Eigen::VectorXd& z) {
        Eigen::VectorXd dz = Eigen::VectorXd::Zero(n);
        const Eigen::Vector2d applied(z[5], uc[1]);
        dz.head(5) = plant.A * z.head(5) + plant.B * applied;
        dz[5] = (uc[0] - z[5]) / tau[0];
        for (int r = 0; r < 2; ++r) {
          const int st = kChannelState[ch[r]];
          const double e_a = z[st] - z[6 + r];
          dz[6 + r] = nominal.A.row(st).dot(z.head(5)) + nominal.B.row(st).dot(uc) +
                      o.k_a[ch[r]] * e_a;
          if (!linearized) continue;
          dz[6 + r] += z[id + r];
          dz[id + r] = o.gamma * o.p[ch[r]] * J.phi.squaredNorm() * e_a -
                       o.gamma * o.sigma * z[id + r];
        }
        return dz;
      };
      const int steps = 2000;
      const double h = T / steps;
      for (int k = 0; k < steps; ++k) {
        const Eigen::VectorXd k1 = field(xi), k2 = field(xi + 0.5 * h * k1),
                              k3 = field(xi + 0.5 * h * k2), k4 = field(xi + h * k3);
        xi += h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
      }
      xi[ip] = uc[0];  // element-wise: GCC 12 misreads a 2-vector into a segment (-Wstringop-overread)
      xi[ip + 1] = uc[1];
      stepped.col(c) = xi;
    }
    EXPECT_LT((closed - stepped).cwiseAbs().maxCoeff(), 1e-9 * stepped.cwiseAbs().maxCoeff())
        << (linearized ? "linearized" : "held");
  }
}

TEST(AnNdiMargins, FlightRecordsEverySampleAndTheWorstOverTheRun) {
  const Start s;
  ClosedLoopOptions o;
  o.h_ref_m = s.trim.x[kH] + 50.0;
  o.u_ref_mps = s.trim.x[kU];
  o.simulation.t_end_s = 20.0;
  const AnNdiResult off = SimulateAnNdi(TwinOtter(), Ice(3.0), s.x0, s.trim.u, AnNdiOptions{}, o);
  o.margins = true;
  const AnNdiResult r = SimulateAnNdi(TwinOtter(), Ice(3.0), s.x0, s.trim.u, AnNdiOptions{}, o);
  ASSERT_EQ(r.loop.summary.status, FlightStatus::kOk) << r.loop.summary.message;
  // The analysis does not touch the flight.
  ASSERT_EQ(r.loop.samples.size(), off.loop.samples.size());
  for (std::size_t k = 0; k < r.loop.samples.size(); ++k) {
    ASSERT_EQ(r.loop.samples[k].base.h, off.loop.samples[k].base.h);
    ASSERT_EQ(r.loop.samples[k].delta_e_cmd, off.loop.samples[k].delta_e_cmd);
  }
  EXPECT_TRUE(std::isnan(off.loop.summary.min_pm_deg));
  const ClosedLoopSummary& m = r.loop.summary;
  EXPECT_EQ(m.margin_failures, 0);
  double pm = std::numeric_limits<double>::infinity(), alpha = pm, delay = pm;
  for (std::size_t k = 0; k + 1 < r.diagnostics.size(); ++k) {
    const LoopMargins& lm = r.diagnostics[k].margins;
    ASSERT_EQ(lm.status, MarginStatus::kOk) << "row " << k << ": " << lm.message;
    EXPECT_TRUE(lm.closed_loop_stable) << "row " << k;
    pm = std::min({pm, lm.e.pm_deg, lm.t.pm_deg});
    delay = std::min({delay, lm.e.delay_margin_s, lm.t.delay_margin_s});
    alpha = std::min(alpha, lm.disk_alpha);
    // Every frequency lies on the half circle [0, π/T].
    for (double w : {lm.e.wc, lm.t.wc, lm.disk_w}) {
      if (!std::isnan(w)) {
        EXPECT_LE(w, std::numbers::pi / o.simulation.dt_s * (1 + 1e-12));
      }
    }
  }
  EXPECT_EQ(r.diagnostics.back().margins.status, MarginStatus::kNotRun);  // no sample there
  EXPECT_EQ(m.min_pm_deg, pm);
  EXPECT_EQ(m.min_delay_margin_s, delay);
  EXPECT_EQ(m.min_disk_alpha, alpha);
  EXPECT_GT(alpha, 0.0);
  EXPECT_TRUE(std::isfinite(m.min_pm_deg));
}

TEST(AnNdiMargins, ActuatorLagsOnBothChannelsLowerThePhaseMargins) {
  // The largest sampled loop (order 13: both lags, observer, estimates, u[k−1]) is analysed at
  // every sample, and the lags cost phase.
  const Start s;
  const Aircraft ac = TwinOtter();
  const IcingModel ice = Ice(3.0);
  ClosedLoopOptions o;
  o.h_ref_m = s.trim.x[kH] + 50.0;
  o.u_ref_mps = s.trim.x[kU];
  o.simulation.t_end_s = 10.0;
  o.margins = true;
  PlantSpec spec;
  spec.actuators.elevator.tau_s = 0.05;
  spec.actuators.throttle.tau_s = 1.0;
  const AnNdiResult lagged =
      SimulateAnNdi(ac, MakePlant(ac, ice, s.trim.x, spec), s.x0, s.trim.u, AnNdiOptions{}, o);
  const AnNdiResult plain = SimulateAnNdi(ac, ice, s.x0, s.trim.u, AnNdiOptions{}, o);
  ASSERT_EQ(lagged.loop.summary.status, FlightStatus::kOk) << lagged.loop.summary.message;
  EXPECT_EQ(lagged.loop.summary.margin_failures, 0);
  ASSERT_EQ(lagged.diagnostics.size(), plain.diagnostics.size());
  for (std::size_t k = 0; k + 1 < lagged.diagnostics.size(); ++k) {
    const LoopMargins& a = lagged.diagnostics[k].margins;
    const LoopMargins& b = plain.diagnostics[k].margins;
    ASSERT_EQ(a.status, MarginStatus::kOk) << "row " << k << ": " << a.message;
    ASSERT_EQ(b.status, MarginStatus::kOk) << "row " << k << ": " << b.message;
  }
  // At t = 0 both loops are linearized at the same trim: the lags cost phase and delay margin
  // on both channels; over the run the least PM is lower.
  const LoopMargins& a = lagged.diagnostics.front().margins;
  const LoopMargins& b = plain.diagnostics.front().margins;
  EXPECT_LT(a.e.pm_deg, b.e.pm_deg);
  EXPECT_LT(a.t.pm_deg, b.t.pm_deg);
  EXPECT_LT(a.e.delay_margin_s, b.e.delay_margin_s);
  EXPECT_LT(lagged.loop.summary.min_pm_deg, plain.loop.summary.min_pm_deg);
}

TEST(AnNdiMargins, RunWithMarginsAllocatesOnlyItsRecordBuffersAndAnalyzer) {
  const Start s;
  std::size_t counts[2];
  const double t_ends[2] = {10.0, 100.0};
  for (int i = 0; i < 2; ++i) {
    ClosedLoopOptions o;
    o.h_ref_m = 1800.0;
    o.margins = true;
    o.simulation.t_end_s = t_ends[i];
    const testing::AllocationScope scope;
    const AnNdiResult r = SimulateAnNdi(TwinOtter(), Ice(3.0), s.x0, s.trim.u, AnNdiOptions{}, o);
    counts[i] = scope.count();
    ASSERT_EQ(r.loop.summary.status, FlightStatus::kOk);
  }
  EXPECT_EQ(counts[0], counts[1]);
  EXPECT_LE(counts[1], 9u);
}

TEST(AnNdiLoop, SingularControlMatrixEndsTheRunWithItsStatus) {
  Aircraft ac = TwinOtter();
  const Start s;
  ac.aero[Aero::kCmde] = 0.0;
  ClosedLoopOptions o;
  o.h_ref_m = 1800.0;
  const AnNdiResult r =
      SimulateAnNdi(ac, IcingModel(ac, IcingSchedule{}), s.x0, s.trim.u, AnNdiOptions{}, o);
  EXPECT_EQ(r.loop.summary.status, FlightStatus::kNdiSingular);
  EXPECT_EQ(ToString(r.loop.summary.status), "ndi_singular");
  EXPECT_NE(r.loop.summary.message.find("at t = 0 s"), std::string::npos) << r.loop.summary.message;
}

}  // namespace
}  // namespace icestab
