// SPDX-License-Identifier: GPL-3.0-or-later
// AN-NDI pieces (paper §3.1): the running z-score, online k-means and Gaussian features against
// hand-computed values; the Lyapunov weight update (Eq. 29) against a disturbance the network
// can represent; the singular-g status.
#include "icestab/control/an_ndi.hpp"

#include <cmath>

#include <gtest/gtest.h>

#include "icestab/model/trim.hpp"
#include "icestab/sim/rk4.hpp"
#include "support/test_aircraft.hpp"

namespace icestab {
namespace {

using testing::TwinOtter;

TEST(RunningZScore, MatchesTheSampleMeanAndStandardDeviation) {
  RbfInput floors = RbfInput::Constant(1e-9);
  RunningZScore z(floors);
  const RbfInput v = (RbfInput() << 1, 2, 3, 4, 5, 6).finished();
  z.Update(v);
  EXPECT_EQ(z.Z(v), RbfInput::Zero());  // one sample: the point is the mean
  for (int k = 2; k <= 4; ++k) z.Update(k * v);
  // Samples {1, 2, 3, 4}·v: mean 2.5·v, sample standard deviation √(5/3)·|v|, so
  // z(4v) = 1.5/√(5/3) = 1.161895003862225 in every component.
  for (int i = 0; i < kRbfInputs; ++i) {
    EXPECT_NEAR(z.mean()[i], 2.5 * v[i], 1e-14);
    EXPECT_NEAR(z.Z(4 * v)[i], 1.161895003862225, 1e-14);
  }
  // A constant input divides by its floor.
  RunningZScore c((RbfInput() << 0.5, 1, 1, 1, 1, 1).finished());
  c.Update(RbfInput::Constant(2.0));
  c.Update(RbfInput::Constant(2.0));
  EXPECT_DOUBLE_EQ(c.Z(RbfInput::Constant(3.0))[0], 2.0);
}

TEST(OnlineKMeans, MovesTheNearestCentreByItsRunningMean) {
  RbfCentres c0 = RbfCentres::Zero();
  c0(0, 1) = 1.0;
  c0(0, 2) = 2.0;
  c0(0, 3) = 10.0;
  OnlineKMeans k(c0);
  auto point = [](double x) {
    RbfInput p = RbfInput::Zero();
    p[0] = x;
    return p;
  };
  // By hand: 0.4 → centre 0 (n = 2): 0 + 0.4/2 = 0.2; 0.9 → centre 1 (n = 2): 1 − 0.1/2 = 0.95;
  // 0.2 → centre 0 (n = 3): 0.2; 0.5 → centre 0 (n = 4): 0.2 + 0.3/4 = 0.275; 7 → centre 3
  // (n = 2): 10 − 3/2 = 8.5.
  EXPECT_EQ(k.Update(point(0.4)), 0);
  EXPECT_EQ(k.Update(point(0.9)), 1);
  EXPECT_EQ(k.Update(point(0.2)), 0);
  EXPECT_EQ(k.Update(point(0.5)), 0);
  EXPECT_EQ(k.Update(point(7.0)), 3);
  EXPECT_NEAR(k.centres()(0, 0), 0.275, 1e-15);
  EXPECT_NEAR(k.centres()(0, 1), 0.95, 1e-15);
  EXPECT_EQ(k.centres()(0, 2), 2.0);
  EXPECT_NEAR(k.centres()(0, 3), 8.5, 1e-15);
  EXPECT_EQ(k.counts()[0], 4);
  EXPECT_EQ(k.counts()[2], 1);
  EXPECT_EQ(k.centres().bottomRows(5), RbfCentres::Zero().bottomRows(5));
}

TEST(GaussianFeatures, Eq27WithTheDefaultCentres) {
  const std::array<double, 4> widths = {100.0, 10.0, 1.0, 0.1};
  // z = 0: ‖c_j‖² = s_j², Φ_j = exp(−½ s_j²/width_j) (values from Python's math.exp).
  const RbfFeatures at0 = GaussianFeatures(RbfInput::Zero(), DefaultInitialCentres(), widths);
  EXPECT_NEAR(at0[0], 0.9888130446112331, 1e-15);
  EXPECT_NEAR(at0[1], 0.9875778004938814, 1e-15);
  EXPECT_NEAR(at0[2], 0.8824969025845955, 1e-15);
  EXPECT_NEAR(at0[3], 1.300729765406762e-05, 1e-19);
  // z = e1: ‖e1 − c_j‖² = 1 − 2 s_j/√6 + s_j².
  RbfInput e1 = RbfInput::Zero();
  e1[0] = 1.0;
  const RbfFeatures at1 = GaussianFeatures(e1, DefaultInitialCentres(), widths);
  EXPECT_NEAR(at1[0], 0.977874711155261, 1e-15);
  EXPECT_NEAR(at1[1], 0.9204317601443929, 1e-15);
  EXPECT_NEAR(at1[2], 0.6564715941689123, 1e-15);
  EXPECT_NEAR(at1[3], 4.001422095967856e-05, 1e-18);
}

TEST(NominalAffine, SplitsTheModelExactly) {
  const TrimResult t = Trim(TwinOtter(), TwinOtter().aero, TrimOptions{});
  const AffineChannels a = NominalAffine(TwinOtter(), t.x);
  const StateVector f = LongitudinalDerivative<double>(TwinOtter(), TwinOtter().aero, t.x, t.u);
  for (int i = 0; i < kNdiChannels; ++i) {
    const double affine = a.f[i] + a.g.row(i).dot(t.u);
    EXPECT_NEAR(affine, f[kChannelState[i]], 1e-12) << ChannelName(i);
  }
  // Thrust acts on u̇ only, the elevator on ẇ and q̇ (the body-axis model, Eqs. 2–6).
  EXPECT_EQ(a.g(kChannelU, kElevator), 0.0);
  EXPECT_NEAR(a.g(kChannelU, kThrottle), TwinOtter().max_thrust_N() / TwinOtter().mass_kg, 1e-9);
  EXPECT_EQ(a.g(kChannelQ, kThrottle), 0.0);
  EXPECT_LT(a.g(kChannelQ, kElevator), 0.0);  // trailing edge down pitches the nose down
}

// The observer and weights against a disturbance d = W*ᵀΦ the network represents, Φ held
// (one sample): with the Lyapunov update (Eq. 29) the observer error e_a = x − x_a decays to
// zero and d̂ → d; without it e_a settles at d/k_a (Eq. 24 with d̂ = 0).
double ObserverErrorAfter(bool adapt, ChannelVector* d_hat_end, ChannelVector* d_true) {
  const Aircraft& ac = TwinOtter();
  const TrimResult t = Trim(ac, ac.aero, TrimOptions{});
  AnNdiOptions o;
  o.adapt = adapt;
  o.sigma = 0.0;
  AnNdiController ctl(ac, o, t.x);
  ControlVector u;
  EXPECT_TRUE(ctl.Sample(t.x, t.u, t.x[kH], t.x[kU], &u));
  u = t.u;  // hold the trim controls: the test is about the observer, not the loop
  RbfWeights w_star = RbfWeights::Zero();
  w_star.col(kChannelU) << 0.02, -0.01, 0.03, 0.0;
  w_star.col(kChannelW) << -0.01, 0.02, 0.0, 0.01;
  w_star.col(kChannelQ) << 0.0005, 0.0, -0.0003, 0.0;
  const ChannelVector d = w_star.transpose() * ctl.last().phi;
  *d_true = d;
  using Y = Eigen::Matrix<double, kNumStates + kNdiChannels + 12, 1>;
  Y y = Y::Zero();
  y.head<kNumStates>() = t.x;
  y.segment<kNdiChannels>(kNumStates) = ctl.state().x_a;
  auto f = [&](double, const Y& yy) {
    const StateVector x = yy.head<kNumStates>();
    AdaptiveState s;
    s.x_a = yy.segment<kNdiChannels>(kNumStates);
    s.w = Eigen::Map<const RbfWeights>(yy.data() + kNumStates + kNdiChannels);
    Y dy;
    StateVector xdot = LongitudinalDerivative<double>(ac, ac.aero, x, u);
    for (int i = 0; i < kNdiChannels; ++i) xdot[kChannelState[i]] += d[i];
    dy.head<kNumStates>() = xdot;
    const AdaptiveState ds = ctl.Rates(x, u, s);
    dy.segment<kNdiChannels>(kNumStates) = ds.x_a;
    Eigen::Map<RbfWeights>(dy.data() + kNumStates + kNdiChannels) = ds.w;
    return dy;
  };
  const double h = 0.01;
  for (int k = 0; k < 3000; ++k) Rk4Step(f, k * h, h, &y);  // 30 s
  AdaptiveState s;
  s.x_a = y.segment<kNdiChannels>(kNumStates);
  s.w = Eigen::Map<const RbfWeights>(y.data() + kNumStates + kNdiChannels);
  *d_hat_end = ctl.DisturbanceEstimate(s);
  double e = 0.0;
  for (int i = 0; i < kNdiChannels; ++i) {
    e = std::max(e, std::abs((y[kChannelState[i]] - s.x_a[i]) / d[i]));
  }
  return e;  // max over channels of |e_a| / |d|
}

TEST(AnNdiController, LyapunovUpdateRemovesTheObserverErrorOfARepresentableDisturbance) {
  ChannelVector d_hat, d;
  const double without = ObserverErrorAfter(false, &d_hat, &d);
  EXPECT_EQ(d_hat, ChannelVector::Zero());
  // e_a → d/k_a: |e_a|/|d| → 1/k_a = 0.8 (u, w) and 2 (q).
  EXPECT_GT(without, 0.7);
  const double with = ObserverErrorAfter(true, &d_hat, &d);
  EXPECT_LT(with, 0.02 * without);
  for (int i = 0; i < kNdiChannels; ++i) {
    EXPECT_NEAR(d_hat[i], d[i], 0.02 * std::abs(d[i])) << ChannelName(i);
  }
}

TEST(AnNdiController, SingularControlMatrixIsAStatusNotACrash) {
  Aircraft ac = TwinOtter();
  const TrimResult t = Trim(ac, ac.aero, TrimOptions{});
  ac.aero[Aero::kCmde] = 0.0;  // the elevator no longer moves q̇: g loses rank
  AnNdiController ctl(ac, AnNdiOptions{}, t.x);
  ControlVector u = ControlVector::Constant(-7.0);
  EXPECT_FALSE(ctl.Sample(t.x, t.u, t.x[kH] + 10.0, t.x[kU], &u));
  EXPECT_EQ(u, ControlVector::Constant(-7.0));
  EXPECT_NE(ctl.failure().find("singular"), std::string::npos) << ctl.failure();
}

TEST(AnNdiOptions, ValidateNamesTheBadValue) {
  AnNdiOptions o;
  EXPECT_EQ(o.Validate(), "");
  o.widths[2] = 0.0;
  EXPECT_NE(o.Validate().find("widths"), std::string::npos);
  o = AnNdiOptions{};
  o.k_a[1] = -1.0;
  EXPECT_NE(o.Validate().find("k_a"), std::string::npos);
}

}  // namespace
}  // namespace icestab
