// SPDX-License-Identifier: GPL-3.0-or-later
// ARS-LQR design (paper Eqs. 39–55): servo augmentation, Λ readings, gains and certificates,
// checked against independent computations (Eigen eigensolvers on the assembled matrices,
// the CARE residual recomputed here).
#include "icestab/control/ars_lqr.hpp"

#include <algorithm>
#include <cmath>

#include <Eigen/Eigenvalues>
#include <gtest/gtest.h>

#include "icestab/model/icing.hpp"
#include "icestab/model/trim.hpp"
#include "support/alloc_counter.hpp"
#include "support/test_aircraft.hpp"

namespace icestab {
namespace {

using testing::TwinOtter;

struct Plant {
  TrimResult trim;
  Linearization clean;
  Linearization iced;  // κ = 3, s = 1, at the trim state
};

const Plant& GetPlant() {
  static const Plant p = [] {
    Plant q;
    q.trim = Trim(TwinOtter(), TwinOtter().aero, TrimOptions{});
    Linearize(TwinOtter(), TwinOtter().aero, q.trim.x, q.trim.u, &q.clean);
    IcingSchedule s;
    s.kappa = 3.0;
    const IcingModel ice(TwinOtter(), s);
    Linearize(TwinOtter(), ice.AtFraction(1.0), q.trim.x, q.trim.u, &q.iced);
    return q;
  }();
  return p;
}

double MaxReal(const Eigen::VectorXcd& v) {
  double m = -1e300;
  for (int i = 0; i < v.size(); ++i) m = std::max(m, v[i].real());
  return m;
}

// Short-period real part: the eigenvalue of largest modulus of the [w, q, θ, u] block.
double ShortPeriodReal(const StateMatrix& A) {
  const Eigen::Matrix4d block = A.bottomRightCorner<4, 4>();
  Eigen::EigenSolver<Eigen::Matrix4d> es(block);
  std::complex<double> best = 0.0;
  for (int i = 0; i < 4; ++i) {
    if (std::abs(es.eigenvalues()[i]) > std::abs(best)) best = es.eigenvalues()[i];
  }
  return best.real();
}

TEST(ArsLqr, FullStructureAugmentsAsEq42) {
  const Plant& p = GetPlant();
  ArsLqrController c(ArsLqrOptions{}, p.clean.A, p.clean.B);
  ASSERT_TRUE(c.Redesign(p.clean.A, p.clean.B)) << c.failure();
  const LoopDesign& d = c.design(kLoopFull);
  ASSERT_EQ(d.Abar.rows(), 7);
  // Ā = [[0, C], [0, A]] with C selecting h and u; B̄ = [[0], [B]].
  EXPECT_EQ(d.Abar.topLeftCorner(2, 2).norm(), 0.0);
  EXPECT_EQ(d.Abar(0, 2), 1.0);  // h̃' = ḣ
  EXPECT_EQ(d.Abar(1, 6), 1.0);  // ũ' = u̇
  EXPECT_EQ(d.Abar.topRightCorner(2, 5).sum(), 2.0);
  EXPECT_EQ((d.Abar.bottomRightCorner(5, 5) - p.clean.A).norm(), 0.0);
  EXPECT_EQ(d.Bbar.topRows(2).norm(), 0.0);
  EXPECT_EQ((d.Bbar.bottomRows(5) - p.clean.B).norm(), 0.0);
  // Table 8 cruise weights in z̄ order.
  EXPECT_EQ(d.Q(0, 0), 1e-11);
  EXPECT_EQ(d.Q(3, 3), 40.0);
  EXPECT_EQ(d.R(1, 1), 4000.0);
}

TEST(ArsLqr, OpenLoopEigenvaluesOfAbarAreThoseOfAPlusIntegratorZeros) {
  const Plant& p = GetPlant();
  ArsLqrController c(ArsLqrOptions{}, p.clean.A, p.clean.B);
  ASSERT_TRUE(c.Redesign(p.iced.A, p.iced.B));
  const LoopDesign& d = c.design(kLoopFull);
  Eigen::MatrixXd abar = d.Abar;
  Eigen::EigenSolver<Eigen::MatrixXd> es(abar);
  // Every recorded eigenvalue is within rounding of one computed here from Ā itself.
  for (int i = 0; i < d.eig_abar.size(); ++i) {
    double best = 1e300;
    for (int j = 0; j < es.eigenvalues().size(); ++j) {
      best = std::min(best, std::abs(es.eigenvalues()[j] - d.eig_abar[i]));
    }
    EXPECT_LT(best, 1e-8) << d.eig_abar[i];
  }
}

TEST(ArsLqr, GainSolvesTheShiftedRiccatiEquationAndIsCertified) {
  const Plant& p = GetPlant();
  ArsLqrController c(ArsLqrOptions{}, p.clean.A, p.clean.B);
  ASSERT_TRUE(c.Redesign(p.iced.A, p.iced.B));
  const LoopDesign& d = c.design(kLoopFull);
  ASSERT_GT(d.lambda, 0.1);
  const Eigen::MatrixXd As = Eigen::MatrixXd(d.Abar) + d.lambda * Eigen::MatrixXd::Identity(7, 7);
  const Eigen::MatrixXd B = d.Bbar, Q = d.Q, R = d.R, P = d.P, K = d.K;
  // Eq. 54 residual and Eq. 55 gain, recomputed here.
  const Eigen::MatrixXd res = As.transpose() * P + P * As - P * B * R.inverse() * B.transpose() * P + Q;
  const double scale = (As.transpose() * P).norm() + (P * As).norm() +
                       (P * B * R.inverse() * B.transpose() * P).norm() + Q.norm();
  EXPECT_LT(res.norm() / scale, 1e-12);
  EXPECT_LT((K - R.inverse() * B.transpose() * P).norm(), 1e-9 * K.norm());
  // Certificate (Fig. 13's claim): every eigenvalue of Ā − B̄K̄ has real part < −Λ.
  Eigen::EigenSolver<Eigen::MatrixXd> es(Eigen::MatrixXd(d.Abar) - B * K);
  EXPECT_LT(MaxReal(es.eigenvalues()), -d.lambda);
  // Both integrator zeros are mirrored to about −2Λ: a (near-)double eigenvalue, whose
  // computed value is sensitive to rounding at ~√eps relative, hence 1e-6.
  EXPECT_NEAR(MaxReal(es.eigenvalues()), d.closed_abscissa, 1e-6);
  EXPECT_NEAR(d.certificate_margin, -d.lambda - d.closed_abscissa, 1e-15);
}

TEST(ArsLqr, ModeShiftLambdaIsGainTimesShortPeriodShift) {
  const Plant& p = GetPlant();
  ArsLqrController c(ArsLqrOptions{}, p.clean.A, p.clean.B);
  ASSERT_TRUE(c.Redesign(p.iced.A, p.iced.B));
  // Ice moves the short period right and the phugoid left: Λ = 1.1 × the short-period shift.
  const double shift = ShortPeriodReal(p.iced.A) - ShortPeriodReal(p.clean.A);
  EXPECT_GT(shift, 0.3);
  EXPECT_NEAR(c.design(kLoopFull).lambda, 1.1 * shift, 1e-10);
  // Clean plant: no shift, Λ = 0.
  ASSERT_TRUE(c.Redesign(p.clean.A, p.clean.B));
  EXPECT_NEAR(c.design(kLoopFull).lambda, 0.0, 1e-12);
}

TEST(ArsLqr, LiteralAndAbscissaReadingsGiveZeroLambdaUnderIce) {
  const Plant& p = GetPlant();
  for (LambdaMode mode : {LambdaMode::kLiteral, LambdaMode::kAbscissa}) {
    ArsLqrOptions o;
    o.lambda.mode = mode;
    ArsLqrController c(o, p.clean.A, p.clean.B);
    ASSERT_TRUE(c.Redesign(p.iced.A, p.iced.B));
    EXPECT_EQ(c.design(kLoopFull).lambda, 0.0) << ToString(mode);
    EXPECT_EQ(c.design(kLoopFull).lambda_bar, 0.0);  // the integrators' structural zero
  }
}

TEST(ArsLqr, FixedLambdaAndFloor) {
  const Plant& p = GetPlant();
  ArsLqrOptions o;
  o.lambda.mode = LambdaMode::kFixed;
  o.lambda.value = 0.25;
  ArsLqrController c(o, p.clean.A, p.clean.B);
  ASSERT_TRUE(c.Redesign(p.clean.A, p.clean.B));
  EXPECT_EQ(c.design(0).lambda, 0.25);
  EXPECT_LT(c.design(0).closed_abscissa, -0.25);
  o.lambda.mode = LambdaMode::kLiteral;
  o.lambda.floor = 0.1;
  ArsLqrController f(o, p.clean.A, p.clean.B);
  ASSERT_TRUE(f.Redesign(p.clean.A, p.clean.B));
  EXPECT_EQ(f.design(0).lambda, 0.1);
}

TEST(ArsLqr, RateIsMinusKTimesAugmentedState) {
  const Plant& p = GetPlant();
  ArsLqrController c(ArsLqrOptions{}, p.clean.A, p.clean.B);
  ASSERT_TRUE(c.Redesign(p.iced.A, p.iced.B));
  ServoSignals s;
  s.x = p.trim.x;
  s.x[kH] += 3.0;
  s.xdot << 0.5, -0.1, 0.02, 0.01, -0.3;
  s.h_ref = p.trim.x[kH];
  s.u_ref = p.trim.x[kU] + 1.0;
  Eigen::Matrix<double, 7, 1> z;
  z << 3.0, -1.0, 0.5, -0.1, 0.02, 0.01, -0.3;  // [h̃, ũ, ḣ, ẇ, q̇, θ̇, u̇]
  const Eigen::Vector2d expected = -(Eigen::MatrixXd(c.design(0).K) * z);
  const ServoRates r = c.Rate(s);
  EXPECT_NEAR(r.control_rate[0], expected[0], 1e-15 * (1 + std::abs(expected[0])));
  EXPECT_NEAR(r.control_rate[1], expected[1], 1e-15 * (1 + std::abs(expected[1])));
}

TEST(ArsLqr, SequentialStructureHasThreeLoopsAsEqs57To60) {
  const Plant& p = GetPlant();
  ArsLqrOptions o;
  o.structure = ServoStructure::kSequential;
  o.weights = PaperClimbWeights();
  ArsLqrController c(o, p.clean.A, p.clean.B);
  ASSERT_TRUE(c.Redesign(p.iced.A, p.iced.B)) << c.failure();
  ASSERT_EQ(c.loops(), 3);
  const LoopDesign& v = c.design(kLoopVelocity);  // Eq. 57: [ũ, u̇], δt
  ASSERT_EQ(v.Abar.rows(), 2);
  EXPECT_EQ(v.Abar(1, 1), p.iced.A(kU, kU));
  EXPECT_EQ(v.Bbar(1, 0), p.iced.B(kU, kThrottle));
  const LoopDesign& o_ = c.design(kLoopOuter);  // Eq. 60: [h̃, ḣ, θ̇], virtual input q
  ASSERT_EQ(o_.Abar.rows(), 3);
  EXPECT_EQ(o_.Abar(1, 2), p.iced.A(kH, kTheta));
  EXPECT_EQ(o_.Bbar(2, 0), p.iced.A(kTheta, kQ));  // θ̇ = q
  const LoopDesign& in = c.design(kLoopInner);  // Eq. 59: [q̃, ẇ, q̇], δe
  ASSERT_EQ(in.Abar.rows(), 3);
  EXPECT_EQ(in.Abar(1, 1), p.iced.A(kW, kW));
  EXPECT_EQ(in.Bbar(2, 0), p.iced.B(kQ, kElevator));
  for (int l = 0; l < 3; ++l) EXPECT_GT(c.design(l).certificate_margin, 0.0) << l;
}

TEST(ArsLqr, RedesignAndRateDoNotAllocate) {
  const Plant& p = GetPlant();
  for (ServoStructure s : {ServoStructure::kFull, ServoStructure::kSequential}) {
    ArsLqrOptions o;
    o.structure = s;
    ArsLqrController c(o, p.clean.A, p.clean.B);
    ASSERT_TRUE(c.Redesign(p.clean.A, p.clean.B));  // first (cold) design
    ServoSignals sig;
    sig.x = p.trim.x;
    sig.xdot.setZero();
    const testing::AllocationScope scope;
    for (int i = 0; i < 20; ++i) {
      ASSERT_TRUE(c.Redesign(i % 2 ? p.clean.A : p.iced.A, i % 2 ? p.clean.B : p.iced.B));
      const ServoRates r = c.Rate(sig);
      ASSERT_TRUE(std::isfinite(r.control_rate[0]));
    }
    EXPECT_EQ(scope.count(), 0u) << ToString(s);
  }
}

TEST(ArsLqr, OptionsValidate) {
  ArsLqrOptions o;
  EXPECT_EQ(o.Validate(), "");
  o.weights.r[0] = 0.0;
  EXPECT_NE(o.Validate().find("R weight"), std::string::npos);
  o = {};
  o.lambda.gain = -1.0;
  EXPECT_NE(o.Validate().find("lambda.gain"), std::string::npos);
}

}  // namespace
}  // namespace icestab
