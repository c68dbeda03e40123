// SPDX-License-Identifier: GPL-3.0-or-later
// The AN-NDI loop on the nonlinear aircraft: plain NDI on the clean aircraft, the first-order
// velocity dynamics the inversion imposes, the RBF's estimate of the icing disturbance, the
// comparison metrics recomputed from the recorded time series, and no allocation per step.
#include "icestab/sim/an_ndi_loop.hpp"

#include <cmath>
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
