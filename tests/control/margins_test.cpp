// SPDX-License-Identifier: GPL-3.0-or-later
// Robustness margins (docs/margins.md): analytic loops with margins known in closed form, the
// spinning satellite of Seiler, Packard & Gahinet (2020), the LQR guarantee on ARS-LQR
// designs with Λ = 0, the loop assembly against independent constructions, the scipy
// reference (tools/make_margins_reference.py), statuses and allocation.
#include "icestab/control/margins.hpp"

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <complex>
#include <cstdio>
#include <fstream>
#include <limits>
#include <map>
#include <numbers>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "icestab/model/icing.hpp"
#include "icestab/model/trim.hpp"
#include "support/alloc_counter.hpp"
#include "support/test_aircraft.hpp"

namespace icestab {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kPi = std::numbers::pi;
// Closed-form cases: the refined crossings and peaks are exact to rounding; 1e-9 leaves room
// for the Newton and Brent stopping rules.
constexpr double kAnalyticTol = 1e-9;
// The scipy reference: frequencies to 1e-6 relative, margins to 1e-4 (issue 14's acceptance).
constexpr double kRefFrequencyTol = 1e-6;
constexpr double kRefMarginTol = 1e-4;
// The frequency of a disk-margin peak, held to the same 1e-6 but tracked apart: a smooth
// maximum fixes its frequency only to about the square root of the value's resolution.
constexpr double kRefPeakFrequencyTol = 1e-6 * (1.0 + 1e-12);
// LQR guarantee (Lavretsky & Wise 2013, ch. 2): PM ≥ 60°, lower GM ≤ 20·log10(1/2).
const double kHalfDb = 20.0 * std::log10(0.5);

double Db(double k) { return 20.0 * std::log10(k); }

// Transfer of a SISO state-space system (a, b, c, d) on both channels: L = diag(L1, L2),
// so the loop-at-a-time margins of each channel are those of its own scalar loop.
LoopTransfer Diagonal(const Eigen::MatrixXd& a, const Eigen::VectorXd& b,
                      const Eigen::RowVectorXd& c, double d) {
  const int n = static_cast<int>(a.rows());
  LoopTransfer L;
  L.A.setZero(2 * n, 2 * n);
  L.B.setZero(2 * n, 2);
  L.C.setZero(2, 2 * n);
  for (int k = 0; k < 2; ++k) {
    L.A.block(k * n, k * n, n, n) = a;
    L.B.block(k * n, k, n, 1) = b;
    L.C.block(k, k * n, 1, n) = c;
    L.D(k, k) = d;
  }
  return L;
}

// k / (s + p)^m in controllable companion form.
LoopTransfer PowerLoop(double k, double p, int m) {
  Eigen::MatrixXd a = Eigen::MatrixXd::Zero(m, m);
  for (int i = 0; i < m; ++i) {
    a(i, i) = -p;
    if (i + 1 < m) a(i + 1, i) = 1.0;  // cascade of m first-order lags
  }
  Eigen::VectorXd b = Eigen::VectorXd::Zero(m);
  b[0] = 1.0;
  Eigen::RowVectorXd c = Eigen::RowVectorXd::Zero(m);
  c[m - 1] = k;
  return Diagonal(a, b, c, 0.0);
}

const LoopMargins& Analyze(const LoopTransfer& L) {
  static MarginAnalyzer analyzer;
  const LoopMargins& m = analyzer.Compute(L);
  EXPECT_EQ(m.status, MarginStatus::kOk) << m.message;
  return m;
}

TEST(Margins, FirstOrderLagHasPhaseMargin120AndNoGainMargin) {
  // L = 2/(s + 1): |L| = 1 at ω = √3, ∠L = −60°; the phase never reaches −180°; the
  // supremum of |S − ½| = |(1 − L)/(2(1 + L))| is ½ at ω = ∞, so α = 2.
  const LoopMargins& m = Analyze(PowerLoop(2.0, 1.0, 1));
  for (const ChannelMargins* c : {&m.e, &m.t}) {
    EXPECT_NEAR(c->wc, std::sqrt(3.0), kAnalyticTol);
    EXPECT_NEAR(c->pm_deg, 120.0, kAnalyticTol);
    EXPECT_NEAR(c->delay_margin_s, (2.0 * kPi / 3.0) / std::sqrt(3.0), kAnalyticTol);
    EXPECT_EQ(c->gm_low_db, -kInf);
    EXPECT_EQ(c->gm_high_db, kInf);
    EXPECT_NEAR(c->disk_alpha, 2.0, kAnalyticTol);
  }
  EXPECT_TRUE(m.closed_loop_stable);
  EXPECT_NEAR(m.closed_loop_abscissa, -3.0, kAnalyticTol);
}

TEST(Margins, ThirdOrderLagHasUpperGainMarginAtPhaseCrossover) {
  // L = 2/(s + 1)³: ∠L = −180° at ω = √3 where |L| = 2/8, so GM = 4 (+12.04 dB); |L| = 1 at
  // ω² = 2^(2/3) − 1, PM = 180° − 3·atan(ω).
  const LoopMargins& m = Analyze(PowerLoop(2.0, 1.0, 3));
  const double wc = std::sqrt(std::cbrt(4.0) - 1.0);
  for (const ChannelMargins* c : {&m.e, &m.t}) {
    EXPECT_NEAR(c->gm_high_db, Db(4.0), kAnalyticTol);
    EXPECT_NEAR(c->w_gm_high, std::sqrt(3.0), kAnalyticTol);
    EXPECT_EQ(c->gm_low_db, -kInf);
    EXPECT_NEAR(c->wc, wc, kAnalyticTol);
    EXPECT_NEAR(c->pm_deg, 180.0 - 3.0 * std::atan(wc) * 180.0 / kPi, kAnalyticTol);
  }
}

// L = diag(k·p^m/(s + p)^m, L2): two decoupled scalar loops of different speeds in one
// realization (the channel loop of e then carries L2's closed states, and vice versa).
LoopTransfer TwoSpeedLoop(int m, double p_slow, double p_fast) {
  const LoopTransfer slow = PowerLoop(2.0 * std::pow(p_slow, m), p_slow, m);
  const LoopTransfer fast = PowerLoop(2.0 * std::pow(p_fast, m), p_fast, m);
  LoopTransfer L;
  L.A.setZero(2 * m, 2 * m);
  L.B.setZero(2 * m, 2);
  L.C.setZero(2, 2 * m);
  L.A.topLeftCorner(m, m) = slow.A.topLeftCorner(m, m);
  L.A.bottomRightCorner(m, m) = fast.A.topLeftCorner(m, m);
  L.B.block(0, 0, m, 1) = slow.B.block(0, 0, m, 1);
  L.B.block(m, 1, m, 1) = fast.B.block(0, 0, m, 1);
  L.C.block(0, 0, 1, m) = slow.C.block(0, 0, 1, m);
  L.C.block(1, m, 1, m) = fast.C.block(0, 0, 1, m);
  return L;
}

TEST(Margins, LowFrequencyCrossingsBesideAFastLoopAreFound) {
  // The crossing tests square their matrices (p = s²), which rounds eigenvalues to about
  // eps·‖M‖² absolutely, i.e. a crossing at ω to eps·‖M‖²/ω: here crossings at 1.7e-3 rad/s
  // in realizations that also hold a 10 rad/s lag (entries up to 2e3), four decades apart.
  // (At six decades, 1e-4 beside 100 rad/s, the third-order case fails — an eigen_failed
  // status and a missed phase crossover — exactly as the unsquared 2N tests did before,
  // docs/margins.md.) Scaled closed forms of FirstOrderLag… and
  // ThirdOrderLag…: 2p/(s + p) crosses |L| = 1 at √3·p with PM 120°; 2p³/(s + p)³ has its
  // phase crossover at √3·p with GM 20·log10(4).
  constexpr double kSlow = 1e-3, kFast = 10.0;
  const LoopMargins& lag = Analyze(TwoSpeedLoop(1, kSlow, kFast));
  const double w_slow = std::sqrt(3.0) * kSlow, w_fast = std::sqrt(3.0) * kFast;
  EXPECT_NEAR(lag.e.wc, w_slow, kAnalyticTol * w_slow);
  EXPECT_NEAR(lag.e.pm_deg, 120.0, kAnalyticTol);
  EXPECT_NEAR(lag.e.delay_margin_s, (2.0 * kPi / 3.0) / w_slow, kAnalyticTol / w_slow);
  EXPECT_NEAR(lag.t.wc, w_fast, kAnalyticTol * w_fast);
  EXPECT_NEAR(lag.t.pm_deg, 120.0, kAnalyticTol);
  const LoopMargins& cubic = Analyze(TwoSpeedLoop(3, kSlow, kFast));
  EXPECT_NEAR(cubic.e.w_gm_high, w_slow, kAnalyticTol * w_slow);
  EXPECT_NEAR(cubic.e.gm_high_db, Db(4.0), kAnalyticTol);
  EXPECT_NEAR(cubic.t.w_gm_high, w_fast, kAnalyticTol * w_fast);
  EXPECT_NEAR(cubic.t.gm_high_db, Db(4.0), kAnalyticTol);
}

TEST(Margins, UnstableOpenLoopHasLowerGainMarginAtZeroFrequency) {
  // L = 2/(s − 1): the closed loop s − 1 + 2k is stable for k > ½, so GM_low = −6.02 dB,
  // met at ω = 0 (L(0) = −2); |L| = 1 at ω = √3 with ∠L = −120°: PM = 60°.
  const LoopMargins& m = Analyze(PowerLoop(2.0, -1.0, 1));
  for (const ChannelMargins* c : {&m.e, &m.t}) {
    EXPECT_NEAR(c->gm_low_db, kHalfDb, kAnalyticTol);
    EXPECT_EQ(c->w_gm_low, 0.0);
    EXPECT_EQ(c->gm_high_db, kInf);
    EXPECT_NEAR(c->wc, std::sqrt(3.0), kAnalyticTol);
    EXPECT_NEAR(c->pm_deg, 60.0, kAnalyticTol);
  }
}

TEST(Margins, IntegratorWithPadeDelayMatchesClosedForm) {
  // L = (1/s)·(1 − sT/2)/(1 + sT/2), T = 0.5: the all-pass keeps |L| = 1/ω, so ωc = 1 and
  // PM = 90° − 2·atan(T/2); ∠L = −180° at ωT/2 = 1 (ω = 4) where |L| = ¼ (GM +12.04 dB).
  // Delay margin PM/ωc. Without the Padé factor: PM = 90°, delay margin π/2 exactly.
  const double T = 0.5;
  Eigen::MatrixXd a(2, 2);
  a << 0.0, 0.0, 1.0, -2.0 / T;  // x1' = u (integrator), x2' = x1 − (2/T)x2
  Eigen::VectorXd b(2);
  b << 1.0, 0.0;
  Eigen::RowVectorXd c(2);
  c << -1.0, 4.0 / T;  // (1 − sT/2)/(1 + sT/2) = −1 + (4/T)/(s + 2/T)
  const LoopMargins& m = Analyze(Diagonal(a, b, c, 0.0));
  const double pm = 90.0 - 2.0 * std::atan(T / 2.0) * 180.0 / kPi;
  EXPECT_NEAR(m.e.wc, 1.0, kAnalyticTol);
  EXPECT_NEAR(m.e.pm_deg, pm, kAnalyticTol);
  EXPECT_NEAR(m.e.delay_margin_s, pm * kPi / 180.0, kAnalyticTol);
  EXPECT_NEAR(m.e.gm_high_db, Db(4.0), kAnalyticTol);
  EXPECT_NEAR(m.e.w_gm_high, 4.0, kAnalyticTol);

  Eigen::MatrixXd a1 = Eigen::MatrixXd::Zero(1, 1);
  const LoopMargins& m1 =
      Analyze(Diagonal(a1, Eigen::VectorXd::Ones(1), Eigen::RowVectorXd::Ones(1), 0.0));
  EXPECT_NEAR(m1.t.pm_deg, 90.0, kAnalyticTol);
  EXPECT_NEAR(m1.t.delay_margin_s, kPi / 2.0, kAnalyticTol);
}

TEST(Margins, SecondOrderServoMatchesClosedFormPhaseMargin) {
  // L = ωn²/(s(s + 2ζωn)): ωc = ωn·√(√(1 + 4ζ⁴) − 2ζ²), PM = atan(2ζ/√(√(1 + 4ζ⁴) − 2ζ²)),
  // no finite gain margin.
  const double wn = 3.0, zeta = 0.3;
  Eigen::MatrixXd a(2, 2);
  a << 0.0, 0.0, 1.0, -2.0 * zeta * wn;  // x1' = u, x2' = x1 − 2ζωn x2
  const LoopMargins& m =
      Analyze(Diagonal(a, Eigen::Vector2d(1.0, 0.0), Eigen::RowVector2d(0.0, wn * wn), 0.0));
  const double r = std::sqrt(std::sqrt(1.0 + 4.0 * std::pow(zeta, 4)) - 2.0 * zeta * zeta);
  EXPECT_NEAR(m.e.wc, wn * r, kAnalyticTol);
  EXPECT_NEAR(m.e.pm_deg, std::atan(2.0 * zeta / r) * 180.0 / kPi, kAnalyticTol);
  EXPECT_EQ(m.e.gm_low_db, -kInf);
  EXPECT_EQ(m.e.gm_high_db, kInf);
}

TEST(Margins, SecondOrderServoDiskMarginMatchesBruteForcePeak) {
  // |S − ½| = |(1 − L)/(2(1 + L))| with L = ωn²/(jω(jω + 2ζωn)), maximised here by a dense
  // scan in ln ω and golden sections (independent of the analyzer's grid and Brent steps).
  const double wn = 3.0, zeta = 0.3;
  auto f = [&](double w) {
    const std::complex<double> s(0.0, w);
    const std::complex<double> L = wn * wn / (s * (s + 2.0 * zeta * wn));
    return std::abs((1.0 - L) / (2.0 * (1.0 + L)));
  };
  double best_x = 0.0, best = 0.0;
  for (int i = 0; i <= 200000; ++i) {
    const double x = -5.0 + 10.0 * i / 200000.0;
    if (f(std::exp(x)) > best) best = f(std::exp(x)), best_x = x;
  }
  double lo = best_x - 1e-4, hi = best_x + 1e-4;
  for (int i = 0; i < 100; ++i) {
    const double m1 = lo + (hi - lo) * 0.381966, m2 = hi - (hi - lo) * 0.381966;
    (f(std::exp(m1)) < f(std::exp(m2)) ? lo : hi) = f(std::exp(m1)) < f(std::exp(m2)) ? m1 : m2;
  }
  best = f(std::exp(0.5 * (lo + hi)));
  Eigen::MatrixXd a(2, 2);
  a << 0.0, 0.0, 1.0, -2.0 * zeta * wn;
  const LoopMargins& m =
      Analyze(Diagonal(a, Eigen::Vector2d(1.0, 0.0), Eigen::RowVector2d(0.0, wn * wn), 0.0));
  EXPECT_NEAR(m.e.disk_alpha, 1.0 / best, 1e-10);
  EXPECT_NEAR(m.e.disk_w, std::exp(0.5 * (lo + hi)), 1e-6);
  // A diagonal loop: μ of a diagonal M is max |M_ii|, so the simultaneous margin is the
  // smaller channel margin.
  EXPECT_NEAR(m.disk_alpha, std::min(m.e.disk_alpha, m.t.disk_alpha), 1e-12);
}

TEST(Margins, LoopBelowUnitGainHasNoCrossover) {
  const LoopMargins& m = Analyze(PowerLoop(0.5, 1.0, 1));
  EXPECT_EQ(m.e.pm_deg, kInf);
  EXPECT_TRUE(std::isnan(m.e.wc));
  EXPECT_EQ(m.e.delay_margin_s, kInf);
  EXPECT_EQ(m.e.n_gain_crossovers, 0);
  EXPECT_EQ(m.e.gm_low_db, -kInf);
  EXPECT_EQ(m.e.gm_high_db, kInf);
}

TEST(Margins, PureGainHasGainMarginAtInfinityAndConstantDisk) {
  // L = diag(−0.5, 0.25), no states: channel e is destabilized by the gain 2 (1 − 0.5k = 0),
  // met at ω = ∞; |S_ii − ½| = |1/(1 + d) − ½| = 1.5 and 0.3; μ of the diagonal M = 1.5.
  LoopTransfer L;
  L.A.resize(0, 0);
  L.B.resize(0, 2);
  L.C.resize(2, 0);
  L.D << -0.5, 0.0, 0.0, 0.25;
  const LoopMargins& m = Analyze(L);
  EXPECT_NEAR(m.e.gm_high_db, Db(2.0), 1e-12);
  EXPECT_EQ(m.e.w_gm_high, kInf);
  EXPECT_EQ(m.e.gm_low_db, -kInf);
  EXPECT_EQ(m.t.gm_high_db, kInf);
  EXPECT_EQ(m.e.pm_deg, kInf);
  EXPECT_NEAR(m.e.disk_alpha, 1.0 / 1.5, 1e-12);
  EXPECT_NEAR(m.t.disk_alpha, 1.0 / 0.3, 1e-12);
  EXPECT_NEAR(m.disk_alpha, 1.0 / 1.5, 1e-12);
  EXPECT_NEAR(m.disk_pm_deg, 2.0 * std::atan(1.0 / 3.0) * 180.0 / kPi, 1e-10);
  EXPECT_NEAR(m.disk_gm_db, Db((2.0 + 2.0 / 3.0) / (2.0 - 2.0 / 3.0)), 1e-10);
}

// Seiler, Packard & Gahinet (2020), spinning satellite, a = 10: P = [[s − a², a(s + 1)],
// [−a(s + 1), s − a²]]/(s² + a²), K = I; minimal realization ẋ = [[0, a], [−a, 0]]x + u,
// y = [[1, a], [−a, 1]]x.
LoopTransfer Satellite() {
  const double a = 10.0;
  LoopTransfer L;
  L.A.resize(2, 2);
  L.A << 0.0, a, -a, 0.0;
  L.B = Eigen::Matrix2d::Identity();
  L.C.resize(2, 2);
  L.C << 1.0, a, -a, 1.0;
  return L;
}

TEST(Margins, SpinningSatelliteHasLargeLoopAtATimeButSmallSimultaneousMargins) {
  // With the other loop closed each channel sees L_i = 1/s (90°, no gain margin, α = 2);
  // the paper gives the simultaneous disk margin α = 0.0997 (±0.87 dB, ±5.7°).
  const LoopMargins& m = Analyze(Satellite());
  for (const ChannelMargins* c : {&m.e, &m.t}) {
    EXPECT_NEAR(c->pm_deg, 90.0, kAnalyticTol);
    EXPECT_NEAR(c->wc, 1.0, kAnalyticTol);
    EXPECT_EQ(c->gm_low_db, -kInf);
    EXPECT_EQ(c->gm_high_db, kInf);
    EXPECT_NEAR(c->disk_alpha, 2.0, 1e-9);
  }
  EXPECT_NEAR(m.disk_alpha, 0.0997, 1e-4);  // the paper rounds to three digits
  EXPECT_NEAR(m.disk_gm_db, 0.87, 5e-3);
  EXPECT_NEAR(m.disk_pm_deg, 5.7, 5e-2);
}

// --- ARS-LQR loops -------------------------------------------------------------------------

struct Plant {
  TrimResult trim;
  Linearization clean;
  std::vector<Linearization> iced;  // κ = 3 at growth fractions 0.25, 0.5, 1
};

const Plant& GetPlant() {
  static const Plant p = [] {
    Plant q;
    q.trim = Trim(testing::TwinOtter(), testing::TwinOtter().aero, TrimOptions{});
    Linearize(testing::TwinOtter(), testing::TwinOtter().aero, q.trim.x, q.trim.u, &q.clean);
    IcingSchedule s;
    s.kappa = 3.0;
    const IcingModel ice(testing::TwinOtter(), s);
    for (double f : {0.25, 0.5, 1.0}) {
      Linearization l;
      Linearize(testing::TwinOtter(), ice.AtFraction(f), q.trim.x, q.trim.u, &l);
      q.iced.push_back(l);
    }
    return q;
  }();
  return p;
}

ArsLqrOptions FixedLambda(ServoWeights w, double lambda) {
  ArsLqrOptions o;
  o.weights = w;
  o.lambda.mode = LambdaMode::kFixed;
  o.lambda.value = lambda;
  return o;
}

TEST(Margins, LqrGuaranteeHoldsPerChannelForFullStructureWithLambdaZero) {
  // Full-state LQR with diagonal R: each channel tolerates gains in [½, ∞) and ±60° of phase
  // with the other closed, on the design model (Lavretsky & Wise 2013, ch. 2).
  const Plant& p = GetPlant();
  MarginAnalyzer analyzer;
  int checked = 0;
  for (const ServoWeights& w : {PaperCruiseWeights(), PaperClimbWeights()}) {
    ArsLqrController c(FixedLambda(w, 0.0), p.clean.A, p.clean.B);
    std::vector<const Linearization*> plants = {&p.clean};
    for (const Linearization& l : p.iced) plants.push_back(&l);
    for (const Linearization* l : plants) {
      ASSERT_TRUE(c.Redesign(l->A, l->B)) << c.failure();
      LoopTransfer L;
      ASSERT_EQ(ArsLqrLoop(ServoStructure::kFull, std::span(&c.design(0), 1), l->A, l->B,
                           XdotSignal::kMeasured, &L),
                MarginStatus::kOk);
      const LoopMargins& m = analyzer.Compute(L);
      ASSERT_EQ(m.status, MarginStatus::kOk) << m.message;
      EXPECT_TRUE(m.closed_loop_stable);
      for (const ChannelMargins* ch : {&m.e, &m.t}) {
        EXPECT_GE(ch->pm_deg, 60.0);
        EXPECT_LE(ch->gm_low_db, kHalfDb);
        EXPECT_EQ(ch->gm_high_db, kInf);
        ++checked;
      }
    }
  }
  EXPECT_EQ(checked, 16);
}

// K̄(jωI − Ā)⁻¹B̄ and C(jωI − A)⁻¹B + D, by Eigen's dense complex LU.
Eigen::Matrix2cd Response(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B,
                          const Eigen::MatrixXd& C, const Eigen::Matrix2d& D, double w) {
  const int n = static_cast<int>(A.rows());
  const Eigen::MatrixXcd M = std::complex<double>(0.0, w) * Eigen::MatrixXcd::Identity(n, n) -
                             A.cast<std::complex<double>>();
  const Eigen::MatrixXcd X = M.partialPivLu().solve(B.cast<std::complex<double>>());
  return C.cast<std::complex<double>>() * X + D.cast<std::complex<double>>();
}

TEST(Margins, FullStructureLoopIsTheLqrLoopOnTheDesignModel) {
  // With ẋ measured, the loop broken at δ equals the one broken at μ = δ̇, K̄(sI − Ā)⁻¹B̄
  // (the integrator commutes with a scalar perturbation per channel).
  const Plant& p = GetPlant();
  ArsLqrController c(ArsLqrOptions{}, p.clean.A, p.clean.B);
  ASSERT_TRUE(c.Redesign(p.iced[2].A, p.iced[2].B));
  const LoopDesign& d = c.design(0);
  LoopTransfer L;
  ASSERT_EQ(ArsLqrLoop(ServoStructure::kFull, std::span(&d, 1), p.iced[2].A, p.iced[2].B,
                       XdotSignal::kMeasured, &L),
            MarginStatus::kOk);
  for (double w : {1e-4, 0.03, 0.7, 5.0, 40.0}) {
    const Eigen::Matrix2cd a = Response(L.A, L.B, L.C, L.D, w);
    const Eigen::Matrix2cd b = Response(d.Abar, d.Bbar, d.K, Eigen::Matrix2d::Zero(), w);
    EXPECT_LT((a - b).norm(), 1e-9 * b.norm()) << "ω = " << w;
  }
}

Eigen::VectorXcd SortedEigenvalues(const Eigen::MatrixXd& M) {
  Eigen::VectorXcd e = Eigen::EigenSolver<Eigen::MatrixXd>(M, false).eigenvalues();
  std::sort(e.data(), e.data() + e.size(), [](auto a, auto b) {
    return a.real() != b.real() ? a.real() < b.real() : a.imag() < b.imag();
  });
  return e;
}

Eigen::MatrixXd ClosedLoop(const LoopTransfer& L) {
  return Eigen::MatrixXd(L.A) - Eigen::MatrixXd(L.B) *
                                    (Eigen::Matrix2d::Identity() + L.D).inverse() *
                                    Eigen::MatrixXd(L.C);
}

TEST(Margins, SequentialLoopClosesToTheControllersOwnRateLaw) {
  // The closed loop of the assembled L against the Jacobian of the controller's implemented
  // law (ArsLqrController::Rate) around the linear plant, states [x, δe, δt, q_cmd]: Rate is
  // affine in its signals, so unit differences give its columns exactly.
  const Plant& p = GetPlant();
  ArsLqrOptions o;
  o.structure = ServoStructure::kSequential;
  o.weights = TunedSequentialWeights();
  ArsLqrController c(o, p.clean.A, p.clean.B);
  const Linearization& l = p.iced[1];
  ASSERT_TRUE(c.Redesign(l.A, l.B)) << c.failure();
  std::vector<LoopDesign> designs = {c.design(0), c.design(1), c.design(2)};
  LoopTransfer L;
  ASSERT_EQ(ArsLqrLoop(ServoStructure::kSequential, designs, l.A, l.B, XdotSignal::kMeasured, &L),
            MarginStatus::kOk);
  ASSERT_EQ(L.A.rows(), 8);
  auto field = [&](const Eigen::VectorXd& z) {
    ServoSignals s;
    s.x = z.head(5);
    const ControlVector u = z.segment(5, 2);
    s.xdot = l.A * s.x + l.B * u;
    s.q_cmd = z[7];
    const ServoRates r = c.Rate(s);
    Eigen::VectorXd dz(8);
    dz << s.xdot, r.control_rate, r.q_cmd_rate;
    return dz;
  };
  Eigen::MatrixXd J(8, 8);
  const Eigen::VectorXd f0 = field(Eigen::VectorXd::Zero(8));
  for (int k = 0; k < 8; ++k) J.col(k) = field(Eigen::VectorXd::Unit(8, k)) - f0;
  const Eigen::VectorXcd a = SortedEigenvalues(ClosedLoop(L)), b = SortedEigenvalues(J);
  EXPECT_LT((a - b).norm(), 1e-8 * b.norm());
}

TEST(Margins, ModelXdotLeavesTheNominalClosedLoopUnchanged) {
  // Both readings of ẋ give the same loop when nothing perturbs the plant inputs.
  const Plant& p = GetPlant();
  ArsLqrController c(ArsLqrOptions{}, p.clean.A, p.clean.B);
  ASSERT_TRUE(c.Redesign(p.iced[2].A, p.iced[2].B));
  LoopTransfer measured, model;
  ASSERT_EQ(ArsLqrLoop(ServoStructure::kFull, std::span(&c.design(0), 1), p.iced[2].A, p.iced[2].B,
                       XdotSignal::kMeasured, &measured),
            MarginStatus::kOk);
  ASSERT_EQ(ArsLqrLoop(ServoStructure::kFull, std::span(&c.design(0), 1), p.iced[2].A, p.iced[2].B,
                       XdotSignal::kModel, &model),
            MarginStatus::kOk);
  const Eigen::VectorXcd a = SortedEigenvalues(ClosedLoop(measured));
  const Eigen::VectorXcd b = SortedEigenvalues(ClosedLoop(model));
  EXPECT_LT((a - b).norm(), 1e-8 * b.norm());
}

// --- scipy reference -----------------------------------------------------------------------

struct RefCase {
  std::string name, kind;
  std::map<std::string, Eigen::MatrixXd> matrices;
  std::map<std::string, double> expect;
};

std::vector<RefCase> LoadReference(const std::string& file = "margins_scipy.txt") {
  std::ifstream in(std::string(ICESTAB_SOURCE_DIR) + "/tests/reference/" + file);
  std::vector<RefCase> cases;
  std::string line;
  while (std::getline(in, line)) {
    std::istringstream ls(line);
    std::string word;
    ls >> word;
    if (word == "case") {
      cases.emplace_back();
      ls >> cases.back().name >> cases.back().kind;
    } else if (word == "expect") {
      std::string key, value;
      ls >> key >> value;
      cases.back().expect[key] = value == "inf"    ? kInf
                                 : value == "-inf" ? -kInf
                                 : value == "nan"  ? std::nan("")
                                                   : std::stod(value);
    } else if (!word.empty() && word != "end" && word[0] != '#') {
      int r = 0, c = 0;
      ls >> r >> c;
      Eigen::MatrixXd M(r, c);
      for (int i = 0; i < r; ++i) {
        std::getline(in, line);
        std::istringstream rs(line);
        for (int j = 0; j < c; ++j) rs >> M(i, j);
      }
      cases.back().matrices[word] = M;
    }
  }
  return cases;
}

LoopTransfer ReferenceLoop(const RefCase& rc) {
  LoopTransfer L;
  if (rc.kind == "loop") {
    L.A = rc.matrices.at("A");
    L.B = rc.matrices.at("B");
    L.C = rc.matrices.at("C");
    L.D = rc.matrices.at("D");
    return L;
  }
  // A frozen full-structure design: the plant is its design model (Ā's and B̄'s lower block).
  LoopDesign d;
  d.n_out = 2, d.n_plant = 5, d.n_in = 2;
  d.Abar = rc.matrices.at("Abar");
  d.Bbar = rc.matrices.at("Bbar");
  d.K = rc.matrices.at("K");
  const StateMatrix A = d.Abar.bottomRightCorner(5, 5);
  const InputMatrix B = d.Bbar.bottomRows(5);
  EXPECT_EQ(ArsLqrLoop(ServoStructure::kFull, std::span(&d, 1), A, B, XdotSignal::kMeasured, &L),
            MarginStatus::kOk);
  return L;
}

// Largest relative differences seen, for the test's closing line (docs/margins.md quotes it).
double worst_frequency = 0.0, worst_peak_frequency = 0.0, worst_margin = 0.0;

void ExpectAgrees(const RefCase& rc, const std::string& key, double got, double tol) {
  const double want = rc.expect.at(key);
  if (std::isinf(want) || std::isnan(want)) {
    EXPECT_TRUE(got == want || (std::isnan(want) && std::isnan(got)))
        << rc.name << " " << key << ": " << got;
    return;
  }
  // Frequencies relative to themselves, margins (dB, deg, s, α) to max(1, |value|).
  const bool frequency = tol == kRefFrequencyTol || tol == kRefPeakFrequencyTol;
  const double scale = frequency ? std::abs(want) : std::max(1.0, std::abs(want));
  const double rel = std::abs(got - want) / scale;
  double& worst = tol == kRefFrequencyTol       ? worst_frequency
                  : tol == kRefPeakFrequencyTol ? worst_peak_frequency
                                                : worst_margin;
  worst = std::max(worst, rel);
  EXPECT_NEAR(got, want, tol * scale) << rc.name << " " << key;
}

// Every recorded margin and frequency of `m` against the reference case; `peaks` also compares
// the per-channel disk-peak frequencies (the satellite's channels have |S_ii − ½| = ½ at every
// ω: no peak frequency).
void ExpectReferenceMargins(const RefCase& rc, const LoopMargins& m, bool peaks) {
  for (const auto& [suffix, ch] :
       {std::pair<std::string, const ChannelMargins*>{"_e", &m.e}, {"_t", &m.t}}) {
    ExpectAgrees(rc, "gm_low_db" + suffix, ch->gm_low_db, kRefMarginTol);
    ExpectAgrees(rc, "gm_high_db" + suffix, ch->gm_high_db, kRefMarginTol);
    ExpectAgrees(rc, "pm_deg" + suffix, ch->pm_deg, kRefMarginTol);
    ExpectAgrees(rc, "delay_margin_s" + suffix, ch->delay_margin_s, kRefMarginTol);
    ExpectAgrees(rc, "disk_alpha" + suffix, ch->disk_alpha, kRefMarginTol);
    if (peaks) ExpectAgrees(rc, "disk_w" + suffix, ch->disk_w, kRefPeakFrequencyTol);
    ExpectAgrees(rc, "wc" + suffix, ch->wc, kRefFrequencyTol);
    ExpectAgrees(rc, "w_gm_low" + suffix, ch->w_gm_low, kRefFrequencyTol);
    ExpectAgrees(rc, "w_gm_high" + suffix, ch->w_gm_high, kRefFrequencyTol);
  }
  ExpectAgrees(rc, "disk_alpha", m.disk_alpha, kRefMarginTol);
  ExpectAgrees(rc, "disk_w", m.disk_w, kRefPeakFrequencyTol);
  ExpectAgrees(rc, "disk_gm_db", m.disk_gm_db, kRefMarginTol);
  ExpectAgrees(rc, "disk_pm_deg", m.disk_pm_deg, kRefMarginTol);
}

TEST(Margins, AgreesWithScipyReference) {
  const std::vector<RefCase> cases = LoadReference();
  ASSERT_GE(cases.size(), 5u);
  MarginAnalyzer analyzer;
  for (const RefCase& rc : cases) {
    const LoopMargins& m = analyzer.Compute(ReferenceLoop(rc));
    ASSERT_EQ(m.status, MarginStatus::kOk) << rc.name << ": " << m.message;
    ExpectReferenceMargins(rc, m, rc.kind == "lqr");
  }
  std::printf(
      "%zu cases; largest relative difference: crossing frequencies %.2g, peak "
      "frequencies %.2g, margins %.2g\n",
      cases.size(), worst_frequency, worst_peak_frequency, worst_margin);
}

// --- sampled loops ---------------------------------------------------------------------------

// K·z^{−m}/(z − 1): a discrete integrator (x[k+1] = x[k] + K·u[k−m]) behind m whole-sample
// delays, states [x; d_m; …; d_1] with d_1[k+1] = u[k], d_{i+1}[k+1] = d_i[k].
LoopTransfer DelayedDiscreteIntegrator(double K, int m) {
  Eigen::MatrixXd a = Eigen::MatrixXd::Zero(m + 1, m + 1);
  Eigen::VectorXd b = Eigen::VectorXd::Zero(m + 1);
  Eigen::RowVectorXd c = Eigen::RowVectorXd::Zero(m + 1);
  a(0, 0) = 1.0;
  c[0] = 1.0;
  if (m == 0) {
    b[0] = K;
  } else {
    a(0, 1) = K;          // x ← d_m
    for (int i = 1; i < m; ++i) a(i, i + 1) = 1.0;  // d_{m−i+1} ← d_{m−i}
    b[m] = 1.0;           // d_1 ← u
  }
  return Diagonal(a, b, c, 0.0);
}

// L(z) = Cd (zI − Ad)⁻¹ Bd + Dd evaluated directly on the unit circle.
Eigen::Matrix2cd DiscreteResponse(const LoopTransfer& L, std::complex<double> z) {
  const int n = static_cast<int>(L.A.rows());
  const Eigen::MatrixXcd M = z * Eigen::MatrixXcd::Identity(n, n) - Eigen::MatrixXd(L.A).cast<std::complex<double>>();
  return Eigen::MatrixXd(L.C).cast<std::complex<double>>() *
             M.partialPivLu().solve(Eigen::MatrixXd(L.B).cast<std::complex<double>>()) +
         L.D.cast<std::complex<double>>();
}

TEST(DiscreteMargins, FirstOrderLoopMatchesClosedForms) {
  // L(z) = k/(z − a), a = 0.5, k = 0.8, T = 0.1 s. Gain crossover |e^{jθ} − a| = k:
  // cos θ_c = (1 + a² − k²)/(2a); PM = π − arg(e^{jθ_c} − a). Phase crossover only at z = −1
  // (ω = π/T): L(−1) = −k/(1 + a), GM_high = (1 + a)/k. S − ½ = (z − a − k)/(2(z − a + k)),
  // whose modulus on the circle is monotonic in cos θ: the disk peak is at θ = 0 or π.
  const double a = 0.5, k = 0.8, T = 0.1;
  const LoopTransfer L = Diagonal(Eigen::MatrixXd::Constant(1, 1, a),
                                  Eigen::VectorXd::Ones(1), Eigen::RowVectorXd::Constant(1, k), 0.0);
  MarginAnalyzer analyzer;
  const LoopMargins& m = analyzer.ComputeDiscrete(L, T);
  ASSERT_EQ(m.status, MarginStatus::kOk) << m.message;
  const double theta = std::acos((1.0 + a * a - k * k) / (2.0 * a));
  const double pm = kPi - std::atan2(std::sin(theta), std::cos(theta) - a);
  const double b = a + k, c = a - k;
  const double peak = 0.5 * std::max(std::abs(1.0 - b) / std::abs(1.0 - c),
                                     std::abs(1.0 + b) / std::abs(1.0 + c));
  ASSERT_GT(std::abs(1.0 + b) / std::abs(1.0 + c), std::abs(1.0 - b) / std::abs(1.0 - c));
  for (const ChannelMargins* ch : {&m.e, &m.t}) {
    EXPECT_NEAR(ch->wc, theta / T, kAnalyticTol * theta / T);
    EXPECT_NEAR(ch->pm_deg, pm * 180.0 / kPi, kAnalyticTol * 180.0);
    EXPECT_NEAR(ch->delay_margin_s, pm / (theta / T), kAnalyticTol);
    EXPECT_NEAR(ch->gm_high_db, Db((1.0 + a) / k), kAnalyticTol);
    EXPECT_NEAR(ch->w_gm_high, kPi / T, kAnalyticTol * kPi / T);  // the Nyquist frequency
    EXPECT_EQ(ch->gm_low_db, -kInf);
    EXPECT_NEAR(ch->disk_alpha, 1.0 / peak, kAnalyticTol);
    EXPECT_NEAR(ch->disk_w, kPi / T, kAnalyticTol * kPi / T);
  }
  EXPECT_NEAR(m.disk_alpha, 1.0 / peak, kAnalyticTol);
  EXPECT_TRUE(m.closed_loop_stable);
  // The closed-loop pole z = a − k: the abscissa is ln|a − k|/T.
  EXPECT_NEAR(m.closed_loop_abscissa, std::log(std::abs(a - k)) / T, kAnalyticTol);
}

TEST(DiscreteMargins, DelayedIntegratorMatchesClosedFormsAndItsDelayMarginCountsSamples) {
  // L(z) = K/(z^m (z − 1)): |L| = K/(2 sin(θ/2)) ⇒ θ_c = 2 asin(K/2); arg L = −mθ − π/2 − θ/2
  // ⇒ PM = π/2 − (m + ½)θ_c, delay margin PM·T/θ_c (s). Phase crossovers where arg L = −π:
  // θ = (π/2)/(m + ½), GM_high = 2 sin(θ/2)/K. A loop with d more whole-sample delays is the
  // same loop with m + d: stable exactly while d·T < the delay margin.
  const double K = 0.3, T = 0.05;
  const double theta_c = 2.0 * std::asin(0.5 * K);
  MarginAnalyzer analyzer;
  double delay_margin_0 = 0.0;
  for (int m : {0, 1, 2}) {
    const LoopMargins& r = analyzer.ComputeDiscrete(DelayedDiscreteIntegrator(K, m), T);
    ASSERT_EQ(r.status, MarginStatus::kOk) << r.message;
    const double pm = kPi / 2.0 - (m + 0.5) * theta_c;
    const double theta_p = (kPi / 2.0) / (m + 0.5);
    EXPECT_NEAR(r.e.wc, theta_c / T, kAnalyticTol * theta_c / T) << m;
    EXPECT_NEAR(r.e.pm_deg, pm * 180.0 / kPi, kAnalyticTol * 180.0) << m;
    EXPECT_NEAR(r.e.delay_margin_s, pm * T / theta_c, kAnalyticTol) << m;
    EXPECT_NEAR(r.e.gm_high_db, Db(2.0 * std::sin(0.5 * theta_p) / K), kAnalyticTol) << m;
    EXPECT_NEAR(r.e.w_gm_high, theta_p / T, kAnalyticTol * theta_p / T) << m;
    EXPECT_EQ(r.e.gm_low_db, -kInf) << m;
    if (m == 0) delay_margin_0 = r.e.delay_margin_s;
  }
  // Whole-sample delays d: stable (spectral radius < 1) for d·T below the delay margin.
  const int d_max = static_cast<int>(std::floor(delay_margin_0 / T));
  ASSERT_GT(d_max, 1);
  for (int d : {d_max, d_max + 1}) {
    const LoopTransfer L = DelayedDiscreteIntegrator(K, d);
    const Eigen::VectorXcd e = SortedEigenvalues(ClosedLoop(L));
    const double rho = e.cwiseAbs().maxCoeff();
    EXPECT_EQ(rho < 1.0, d == d_max) << "d = " << d << ", spectral radius " << rho;
  }
}

TEST(DiscreteMargins, BilinearImageMatchesTheUnitCircleResponse) {
  // A random sampled 2×2 loop of order 6 (fixed seed): L̃(jν) of the bilinear image against
  // L(e^{jωT}) evaluated directly, ωT = 2 atan ν, and the closed-loop spectra: z of the
  // sampled closed loop against (1 + s)/(1 − s) of the image's.
  std::mt19937_64 rng(14);
  auto random = [&rng](int r, int c, double scale) {  // entries uniform in [−scale, scale)
    Eigen::MatrixXd M(r, c);
    for (double& v : M.reshaped()) v = scale * (2.0 * std::ldexp(double(rng() >> 11), -53) - 1.0);
    return M;
  };
  LoopTransfer L;
  L.A = random(6, 6, 0.4);
  L.B = random(6, 2, 1.0);
  L.C = random(2, 6, 1.0);
  L.D = random(2, 2, 0.3);
  LoopTransfer image;
  ASSERT_EQ(BilinearLoop(L, &image), MarginStatus::kOk);
  for (double nu : {1e-4, 0.05, 0.7, 1.0, 3.0, 40.0, 1e4}) {
    const std::complex<double> z = std::polar(1.0, 2.0 * std::atan(nu));
    const Eigen::Matrix2cd direct = DiscreteResponse(L, z);
    const Eigen::Matrix2cd mapped = Response(image.A, image.B, image.C, image.D, nu);
    EXPECT_LT((direct - mapped).norm(), 1e-12 * direct.norm()) << "ν = " << nu;
  }
  const Eigen::VectorXcd zs = SortedEigenvalues(ClosedLoop(L));
  Eigen::VectorXcd mapped = SortedEigenvalues(ClosedLoop(image));
  for (Eigen::Index i = 0; i < mapped.size(); ++i) mapped[i] = (1.0 + mapped[i]) / (1.0 - mapped[i]);
  std::sort(mapped.data(), mapped.data() + mapped.size(), [](auto a, auto b) {
    return a.real() != b.real() ? a.real() < b.real() : a.imag() < b.imag();
  });
  EXPECT_LT((zs - mapped).norm(), 1e-10 * zs.norm());
}

TEST(DiscreteMargins, EigenvalueAtMinusOneIsANyquistPole) {
  LoopTransfer L = Diagonal(Eigen::MatrixXd::Constant(1, 1, -1.0), Eigen::VectorXd::Ones(1),
                            Eigen::RowVectorXd::Ones(1), 0.0);
  MarginAnalyzer analyzer;
  const LoopMargins& m = analyzer.ComputeDiscrete(L, 0.1);
  EXPECT_EQ(m.status, MarginStatus::kNyquistPole);
  EXPECT_EQ(ToString(m.status), "nyquist_pole");
  EXPECT_EQ(m.message, "sampled loop: Ad has an eigenvalue at z = -1 (I + Ad singular)");
  const LoopMargins& bad = analyzer.ComputeDiscrete(PowerLoop(1.0, 0.5, 1), 0.0);
  EXPECT_EQ(bad.status, MarginStatus::kBadInput);
  EXPECT_EQ(bad.message, "sampled loop: the sample period T must be finite and > 0 s");
}

TEST(DiscreteMargins, ZeroOrderHoldOfAScalarLagIsClosedForm) {
  // ẋ = −p x + b u over T: Φ = e^{−pT}, Γ = b(1 − e^{−pT})/p; a double integrator: Φ = [[1, T],
  // [0, 1]], Γ = [T²/2; T].
  HoldStateMatrix Phi;
  HoldInputMatrix Gamma;
  const double p = 3.0, b = 2.0, T = 0.1;
  ASSERT_TRUE(ZeroOrderHold(Eigen::MatrixXd::Constant(1, 1, -p), Eigen::MatrixXd::Constant(1, 1, b),
                            T, &Phi, &Gamma));
  EXPECT_NEAR(Phi(0, 0), std::exp(-p * T), 1e-15);
  EXPECT_NEAR(Gamma(0, 0), b * -std::expm1(-p * T) / p, 1e-15);
  Eigen::Matrix2d A;
  A << 0.0, 1.0, 0.0, 0.0;
  ASSERT_TRUE(ZeroOrderHold(A, Eigen::Vector2d(0.0, 1.0), T, &Phi, &Gamma));
  EXPECT_NEAR((Phi - Eigen::Matrix2d(Eigen::Matrix2d{{1.0, T}, {0.0, 1.0}})).norm(), 0.0, 1e-15);
  EXPECT_NEAR(Gamma(0, 0), 0.5 * T * T, 1e-16);
  EXPECT_NEAR(Gamma(1, 0), T, 1e-16);
  EXPECT_FALSE(ZeroOrderHold(A, Eigen::Vector2d(0.0, 1.0), -T, &Phi, &Gamma));
}

TEST(DiscreteMargins, AgreeWithScipyReference) {
  // Sampled ARS-LQR loops: the scipy reference's zero-order hold (cont2discrete) against
  // ZeroOrderHold, and the unit-circle margins of L(z) = K(zI − Φ)⁻¹Γ against ComputeDiscrete.
  const std::vector<RefCase> cases = LoadReference("margins_discrete_scipy.txt");
  ASSERT_GE(cases.size(), 5u);
  worst_frequency = worst_peak_frequency = worst_margin = 0.0;
  // The hold's entries to 1e-12 of their matrix's largest (expm by Padé on both sides).
  constexpr double kHoldTol = 1e-12;
  MarginAnalyzer analyzer;
  double worst_hold = 0.0;
  for (const RefCase& rc : cases) {
    const double T = rc.expect.at("T");
    HoldStateMatrix Phi;
    HoldInputMatrix Gamma;
    ASSERT_TRUE(ZeroOrderHold(rc.matrices.at("Abar"), rc.matrices.at("Bbar"), T, &Phi, &Gamma));
    const Eigen::MatrixXd& phi_ref = rc.matrices.at("Phi");
    const Eigen::MatrixXd& gamma_ref = rc.matrices.at("Gamma");
    const double e_phi = (Eigen::MatrixXd(Phi) - phi_ref).cwiseAbs().maxCoeff() /
                         phi_ref.cwiseAbs().maxCoeff();
    const double e_gamma = (Eigen::MatrixXd(Gamma) - gamma_ref).cwiseAbs().maxCoeff() /
                           gamma_ref.cwiseAbs().maxCoeff();
    EXPECT_LT(e_phi, kHoldTol) << rc.name;
    EXPECT_LT(e_gamma, kHoldTol) << rc.name;
    worst_hold = std::max({worst_hold, e_phi, e_gamma});
    LoopTransfer L;
    L.A = Phi;
    L.B = Gamma;
    L.C = rc.matrices.at("K");
    L.D.setZero();
    const LoopMargins& m = analyzer.ComputeDiscrete(L, T);
    ASSERT_EQ(m.status, MarginStatus::kOk) << rc.name << ": " << m.message;
    ExpectReferenceMargins(rc, m, true);
  }
  std::printf(
      "%zu sampled cases; hold %.2g; largest relative difference: crossing frequencies %.2g, "
      "peak frequencies %.2g, margins %.2g\n",
      cases.size(), worst_hold, worst_frequency, worst_peak_frequency, worst_margin);
}

// --- statuses and allocation ---------------------------------------------------------------

TEST(Margins, NonFiniteEntryIsBadInput) {
  LoopTransfer L = PowerLoop(2.0, 1.0, 2);
  L.A(1, 0) = std::nan("");
  MarginAnalyzer analyzer;
  const LoopMargins& m = analyzer.Compute(L);
  EXPECT_EQ(m.status, MarginStatus::kBadInput);
  EXPECT_EQ(m.message, "loop: a non-finite entry in A, B, C or D");
}

TEST(Margins, MismatchedSizesAreBadInput) {
  LoopTransfer L = PowerLoop(2.0, 1.0, 2);
  L.C.resize(2, 3);
  L.C.setOnes();
  MarginAnalyzer analyzer;
  const LoopMargins& m = analyzer.Compute(L);
  EXPECT_EQ(m.status, MarginStatus::kBadInput);
  EXPECT_EQ(m.message, "loop: A must be N×N, B N×2, C 2×N");
}

TEST(Margins, SingularReturnDifferenceAtInfinityIsIllPosed) {
  LoopTransfer L = PowerLoop(2.0, 1.0, 1);
  L.D(0, 0) = -1.0;
  MarginAnalyzer analyzer;
  const LoopMargins& m = analyzer.Compute(L);
  EXPECT_EQ(m.status, MarginStatus::kIllPosed);
  EXPECT_EQ(m.message, "loop: I + D is singular (the closed loop is not well posed)");
}

TEST(Margins, ArsLqrLoopRejectsDesignsOfTheWrongStructure) {
  const Plant& p = GetPlant();
  ArsLqrController c(ArsLqrOptions{}, p.clean.A, p.clean.B);
  ASSERT_TRUE(c.Redesign(p.clean.A, p.clean.B));
  LoopTransfer L;
  EXPECT_EQ(ArsLqrLoop(ServoStructure::kSequential, std::span(&c.design(0), 1), p.clean.A,
                       p.clean.B, XdotSignal::kMeasured, &L),
            MarginStatus::kBadInput);
  StateMatrix A = p.clean.A;
  A(0, 0) = kInf;
  EXPECT_EQ(ArsLqrLoop(ServoStructure::kFull, std::span(&c.design(0), 1), A, p.clean.B,
                       XdotSignal::kMeasured, &L),
            MarginStatus::kBadInput);
}

TEST(Margins, InvalidOptionsThrow) {
  MarginOptions o;
  o.grid_points_per_decade = 1;
  EXPECT_THROW(MarginAnalyzer{o}, std::invalid_argument);
}

TEST(Margins, AssemblyAndComputeAllocateNothing) {
  const Plant& p = GetPlant();
  ArsLqrController c(ArsLqrOptions{}, p.clean.A, p.clean.B);
  ASSERT_TRUE(c.Redesign(p.iced[2].A, p.iced[2].B));
  MarginAnalyzer analyzer;
  LoopTransfer L;
  const LoopTransfer satellite = Satellite();
  const testing::AllocationScope scope;
  HoldStateMatrix Phi;
  HoldInputMatrix Gamma;
  LoopTransfer sampled;
  for (int k = 0; k < 3; ++k) {
    ArsLqrLoop(ServoStructure::kFull, std::span(&c.design(0), 1), p.iced[2].A, p.iced[2].B,
               XdotSignal::kMeasured, &L);
    analyzer.Compute(L);
    analyzer.Compute(satellite);
    // The sampled loop: its hold and its unit-circle margins.
    ZeroOrderHold(c.design(0).Abar, c.design(0).Bbar, 0.02, &Phi, &Gamma);
    sampled.A = Phi;
    sampled.B = Gamma;
    sampled.C = c.design(0).K;
    analyzer.ComputeDiscrete(sampled, 0.02);
  }
  EXPECT_EQ(scope.count(), 0u);
  EXPECT_EQ(analyzer.ComputeDiscrete(sampled, 0.02).status, MarginStatus::kOk);
}

}  // namespace
}  // namespace icestab
