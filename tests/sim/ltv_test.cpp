// SPDX-License-Identifier: GPL-3.0-or-later
// The time-varying closed loop (docs/ltv.md): the analyzer on systems whose transition matrix
// is known (Markus–Yamabe, constant matrices, a scalar ẋ = a(t)x), the certificate's bound
// checked against every (s, t) pair of products computed here, and the closed loop's Φ against
// twin nonlinear flights from perturbed initial conditions with the same gains.
#include <cmath>
#include <limits>
#include <memory>
#include <random>

#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <unsupported/Eigen/MatrixFunctions>

#include "icestab/sim/flight.hpp"
#include "icestab/sim/ltv.hpp"
#include "icestab/sim/record_limits.hpp"
#include "support/test_aircraft.hpp"

namespace icestab {
namespace {

using Mat = Eigen::MatrixXd;

// The RK4 step map of ẋ = A(t)x from t to t + h (the derivative of the RK4 step).
template <typename AFun>
LtvMatrix Rk4Map(AFun&& A, double t, double h, double* trace_integral) {
  const Mat A1 = A(t), A2 = A(t + 0.5 * h), A4 = A(t + h);
  const int n = static_cast<int>(A1.rows());
  const Mat I = Mat::Identity(n, n);
  const Mat K1 = A1, K2 = A2 * (I + 0.5 * h * K1), K3 = A2 * (I + 0.5 * h * K2),
            K4 = A4 * (I + h * K3);
  *trace_integral = h / 6.0 * (A1.trace() + 4.0 * A2.trace() + A4.trace());
  return I + h / 6.0 * (K1 + 2.0 * K2 + 2.0 * K3 + K4);
}

struct Flown {
  LtvSummary summary;
  std::vector<Mat> steps;  // M_k
  std::vector<LtvWindow> windows;
  Mat phi;
};

// Feeds an analyzer with the RK4 maps of A(t) over [0, T], a new metric every `every` steps.
template <typename AFun>
Flown Analyze(AFun&& A, double T, double dt, int every, const LtvOptions& o = {}) {
  const int n_steps = static_cast<int>(std::lround(T / dt));
  const int n = static_cast<int>(A(0.0).rows());
  LtvAnalyzer an(n, dt, n_steps, o);
  Flown out;
  for (int k = 0; k < n_steps; ++k) {
    const double t = k * dt;
    if (k % every == 0) an.SetMetric(A(t));
    double tr = 0.0;
    const LtvMatrix M = Rk4Map(A, t, dt, &tr);
    out.steps.push_back(M);
    an.Step(M, tr);
  }
  out.phi = an.phi() * std::exp(an.log_scale());
  out.windows = an.windows();
  out.summary = an.Finish();
  return out;
}

double LogNorm2(const Mat& M) {
  Eigen::JacobiSVD<Mat> svd(M);
  return std::log(svd.singularValues()[0]);
}

// ‖Φ(t, s)‖₂ ≤ c·e^{r(t − s)} for every pair (s, t) of step indices (every `stride`-th start).
void ExpectBoundHolds(const Flown& f, double dt, int stride) {
  const int n_steps = static_cast<int>(f.steps.size());
  const double log_c = std::log(f.summary.bound_constant), r = f.summary.rate_bound;
  for (int s = 0; s < n_steps; s += stride) {
    Mat phi = Mat::Identity(f.steps[0].rows(), f.steps[0].cols());
    double worst = -1e300;
    for (int t = s; t < n_steps; ++t) {
      phi = f.steps[t] * phi;
      worst = std::max(worst, LogNorm2(phi) - (log_c + r * (t + 1 - s) * dt));
    }
    EXPECT_LE(worst, 1e-9) << "bound violated from step " << s;
  }
}

TEST(Ltv, MarkusYamabeGrowsAndIsNotCertified) {
  // Frozen eigenvalues −0.25 ± 0.66j at every t, solutions growing like e^{t/2}.
  auto A = [](double t) {
    const double c = std::cos(t), s = std::sin(t);
    Mat a(2, 2);
    a << -1.0 + 1.5 * c * c, 1.0 - 1.5 * s * c, -1.0 - 1.5 * s * c, -1.0 + 1.5 * s * s;
    return a;
  };
  Eigen::EigenSolver<Mat> es(A(0.7));
  EXPECT_NEAR(es.eigenvalues()[0].real(), -0.25, 1e-12);
  EXPECT_NEAR(std::abs(es.eigenvalues()[0].imag()), std::sqrt(7.0) / 4.0, 1e-12);
  const Flown f = Analyze(A, 100.0, 0.01, 10);
  ASSERT_TRUE(f.summary.computed);
  EXPECT_NEAR(f.summary.growth_exponent, 0.5, 0.005);
  EXPECT_FALSE(f.summary.certified);
  EXPECT_GT(f.summary.rate_bound, 0.0);
  // tr A = −0.5 for every t: the mean trace, and ln |det Φ| / T.
  EXPECT_NEAR(f.summary.mean_trace, -0.5, 1e-12);
  EXPECT_NEAR(f.summary.log_det / 100.0, -0.5, 1e-8);
  // The windows against the closed form Φ(t, s) = X(t)X(s)⁻¹ with the fundamental matrix
  // X(t) = [e^{t/2}(−cos t, sin t), e^{−t}(sin t, cos t)].
  auto X = [](double t) {
    Mat x(2, 2);
    x << -std::exp(0.5 * t) * std::cos(t), std::exp(-t) * std::sin(t),
        std::exp(0.5 * t) * std::sin(t), std::exp(-t) * std::cos(t);
    return x;
  };
  ASSERT_EQ(f.windows.size(), 91u);
  double worst = -1e300;
  for (const LtvWindow& w : f.windows) {
    const double exact = LogNorm2(X(w.t_s + 10.0) * X(w.t_s).inverse());
    EXPECT_NEAR(w.log_growth, exact, 1e-6) << w.t_s;
    worst = std::max(worst, exact);
  }
  EXPECT_NEAR(std::log(f.summary.max_window_growth), worst, 1e-6);
  EXPECT_NEAR(LogNorm2(f.phi), LogNorm2(X(100.0) * X(0.0).inverse()), 1e-6);
}

TEST(Ltv, ConstantNormalMatrixIsCertifiedWithItsExactRate) {
  auto A = [](double) {
    Mat a(2, 2);
    a << -1.0, 3.0, -3.0, -1.0;
    return a;
  };
  const Flown f = Analyze(A, 30.0, 0.01, 3);
  EXPECT_TRUE(f.summary.certified);
  EXPECT_NEAR(f.summary.rate_bound, -1.0, 1e-6);
  EXPECT_NEAR(f.summary.bound_constant, 1.0, 1e-6);
  EXPECT_NEAR(f.summary.growth_exponent, -1.0, 1e-6);
  ExpectBoundHolds(f, 0.01, 97);
}

TEST(Ltv, ConstantNonNormalMatrixIsCertifiedAndTheBoundHolds) {
  auto A = [](double) {
    Mat a(2, 2);
    a << -1.0, 10.0, 0.0, -2.0;
    return a;
  };
  const Flown f = Analyze(A, 20.0, 0.01, 3);
  EXPECT_TRUE(f.summary.certified);
  // No rate below the abscissa can bound e^{At}; with the metric's shift 0.5 the rate is −0.5.
  EXPECT_GE(f.summary.rate_bound, -1.0 - 1e-9);
  // V̇ = zᵀ(2σP − I)z ≤ (2σ − 1/λmax(P))V with σ = 0.5·α = −0.5: at least that rate.
  EXPECT_LE(f.summary.rate_bound, -0.5);
  EXPECT_NEAR(f.summary.growth_exponent, (LogNorm2((A(0.0) * 20.0).exp())) / 20.0, 1e-6);
  ExpectBoundHolds(f, 0.01, 53);
  // The Lyapunov solution is one: (A − σI)ᵀP + P(A − σI) = −I.
  LtvMatrix P;
  ASSERT_TRUE(SolveShiftedLyapunov(A(0.0), -0.5, &P));
  Mat As = A(0.0) + 0.5 * Mat::Identity(2, 2);
  EXPECT_LT((As.transpose() * P + P * As + Mat::Identity(2, 2)).norm(), 1e-12);
  EXPECT_FALSE(SolveShiftedLyapunov(A(0.0), -1.5, &P));
}

TEST(Ltv, ShiftedLyapunovHasASmallResidualWithComplexPairs) {
  // The metric's solve through the real Schur form's 2×2 blocks: random 9×9 loops with complex
  // eigenvalue pairs, shifted halfway to their abscissa; the residual of the equation itself.
  std::mt19937 gen(11);
  std::normal_distribution<double> g;
  for (int trial = 0; trial < 20; ++trial) {
    const int n = 9;
    Mat A(n, n);
    for (int j = 0; j < n; ++j) {
      for (int i = 0; i < n; ++i) A(i, j) = g(gen);
    }
    const Eigen::VectorXcd lambda = A.eigenvalues();
    const double abscissa = lambda.real().maxCoeff();
    A -= (abscissa + 0.3) * Mat::Identity(n, n);  // α(A) = −0.3
    const double sigma = -0.15;
    LtvMatrix P;
    ASSERT_TRUE(SolveShiftedLyapunov(A, sigma, &P)) << trial;
    const Mat As = A - sigma * Mat::Identity(n, n);
    const Mat R = As.transpose() * P + P * As + Mat::Identity(n, n);
    EXPECT_LT(R.norm(), 1e-11 * (1.0 + As.norm() * P.norm())) << trial;
    EXPECT_LT((P - P.transpose()).norm(), 1e-14 * P.norm());
    const Mat Pd = P;
    Eigen::SelfAdjointEigenSolver<Mat> es(Pd);
    EXPECT_GT(es.eigenvalues()[0], 0.0) << trial;  // positive definite
    // The shift beyond the abscissa is refused.
    EXPECT_FALSE(SolveShiftedLyapunov(A, -0.35, &P)) << trial;
  }
}

TEST(Ltv, SymmetricLambdaMaxBoundsTheLargestEigenvalueTightly) {
  // S = Q diag(λ) Qᵀ with λ known, including the clustered spectra of the contraction's Gram
  // matrices (three eigenvalues within 2e-4, two within 1e-9) and negative ones.
  std::mt19937 gen(5);
  std::normal_distribution<double> g;
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int n = 1; n <= kMaxLtvStates; ++n) {
    for (int trial = 0; trial < 20; ++trial) {
      Mat X(n, n);
      for (int j = 0; j < n; ++j) {
        for (int i = 0; i < n; ++i) X(i, j) = g(gen);
      }
      const Mat Q = Eigen::HouseholderQR<Mat>(X).householderQ();
      Eigen::VectorXd lambda(n);
      for (int i = 0; i < n; ++i) lambda[i] = u(gen);
      if (trial % 2 == 0) {
        lambda[0] = 1.0;
        if (n > 1) lambda[1] = 1.0 - 1e-9;
        if (n > 2) lambda[2] = 1.0 - 2e-4;
      }
      const double top = lambda.maxCoeff();
      const Mat S = Q * lambda.asDiagonal() * Q.transpose();
      const double bound = SymmetricLambdaMax(S);
      // The construction's rounding moves the eigenvalues by a few ε.
      EXPECT_GE(bound, top - 1e-14) << n << " " << trial;
      EXPECT_LE(bound, top + 1e-13 * std::max(1.0, std::abs(top))) << n << " " << trial;
    }
  }
  EXPECT_EQ(SymmetricLambdaMax(LtvMatrix::Zero(3, 3)), 0.0);
  LtvMatrix D = LtvMatrix::Zero(4, 4);
  D.diagonal() << -3.0, -1.0, -2.0, -7.0;
  EXPECT_NEAR(SymmetricLambdaMax(D), -1.0, 1e-14);
  D(1, 2) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_TRUE(std::isnan(SymmetricLambdaMax(D)));
}

TEST(Ltv, ScalarSystemHasTheExactTransition) {
  // ẋ = a(t)x with a = −1 + sin t: Φ(T, 0) = exp(−T + 1 − cos T).
  auto A = [](double t) { return Mat::Constant(1, 1, -1.0 + std::sin(t)); };
  const double T = 25.0;
  const Flown f = Analyze(A, T, 0.0025, 4);
  const double exact = -T + 1.0 - std::cos(T);
  EXPECT_NEAR(std::log(f.phi(0, 0)), exact, 1e-9);
  EXPECT_NEAR(f.summary.growth_exponent * T, exact, 1e-9);
  EXPECT_NEAR(f.summary.mean_trace * T, exact, 1e-9);
  EXPECT_NEAR(f.summary.log_det, exact, 1e-8);
  // Scalar: the metric is exact, ρ_k = Φ(t_{k+1}, t_k); the worst 10 s window of a: the rate.
  EXPECT_TRUE(f.summary.certified);
  ExpectBoundHolds(f, 0.0025, 211);
}

TEST(Ltv, TheBoundHoldsForRandomTimeVaryingSystems) {
  std::mt19937 rng(7);
  std::normal_distribution<double> N;
  for (int trial = 0; trial < 6; ++trial) {
    Mat A0(3, 3), A1(3, 3);
    for (int i = 0; i < 9; ++i) {
      A0(i / 3, i % 3) = N(rng);
      A1(i / 3, i % 3) = 2.0 * N(rng);
    }
    A0.diagonal().array() -= 2.0;
    const double w = 0.3 + trial;
    auto A = [&](double t) { return Mat(A0 + std::sin(w * t) * A1); };
    LtvOptions o;
    o.window_s = 2.0;
    o.window_stride_s = 0.5;
    const Flown f = Analyze(A, 12.0, 0.02, 5, o);
    ASSERT_TRUE(f.summary.computed);
    EXPECT_GE(f.summary.bound_constant, 1.0);
    ExpectBoundHolds(f, 0.02, 7);
    // Each window's growth within the bound, and the growth over the run.
    for (const LtvWindow& win : f.windows) {
      EXPECT_LE(win.log_growth, std::log(f.summary.bound_constant) + f.summary.rate_bound * 2.0 + 1e-9);
    }
  }
}

TEST(Ltv, ALongRunDoesNotReserveItsWholeRecordUpFront) {
  // Issue 18: the analyzer of a run of t_end = 10^6 s at dt = 0.02 s (5·10^7 steps, 11 states)
  // reserved ln ρ of every step (400 MB) and every window before the first step.
  const LtvAnalyzer an(kMaxLtvStates, 0.02, 50'000'000, LtvOptions{});
  EXPECT_LE(an.log_contraction().capacity(), kMaxReservedRecords);
  EXPECT_LE(an.windows().capacity(), kMaxReservedRecords);
}

TEST(Ltv, ARunLongerThanTheReservedRecordKeepsEveryStepAndWindow) {
  // ẋ = a x, a = −0.5, RK4 at h = 1 ms: every step's map is p(ah) = Σ_{i≤4} (ah)^i/i! exactly,
  // so ln ρ_k = ln p(ah) and each 2 ms window grows by 2 ln p(ah). kMaxReservedRecords + 1000
  // steps and as many windows (stride 1 ms): the records grow past what was reserved.
  const double a = -0.5, h = 1e-3;
  const int n_steps = static_cast<int>(kMaxReservedRecords) + 1000;
  LtvOptions o;
  o.window_s = 2e-3;
  o.window_stride_s = 1e-3;
  LtvAnalyzer an(1, h, n_steps, o);
  const double x = a * h;
  const double p = 1.0 + x + x * x / 2.0 + x * x * x / 6.0 + x * x * x * x / 24.0;
  const LtvMatrix A = LtvMatrix::Constant(1, 1, a);
  const LtvMatrix M = LtvMatrix::Constant(1, 1, p);
  an.SetMetric(A);
  for (int k = 0; k < n_steps; ++k) an.Step(M, a * h);
  const LtvSummary s = an.Finish();  // contracts the last step too
  const std::vector<double>& log_rho = an.log_contraction();
  const std::vector<LtvWindow>& windows = an.windows();
  ASSERT_EQ(log_rho.size(), static_cast<std::size_t>(n_steps));
  for (double v : log_rho) ASSERT_NEAR(v, std::log(p), 1e-12);
  ASSERT_EQ(windows.size(), static_cast<std::size_t>(n_steps - 1));
  for (std::size_t j = 0; j < windows.size(); ++j) {
    ASSERT_NEAR(windows[j].t_s, static_cast<double>(j) * h, 1e-9) << j;
    ASSERT_NEAR(windows[j].log_growth, 2.0 * std::log(p), 1e-12) << j;
  }
  EXPECT_NEAR(s.growth_exponent, std::log(p) / h, 1e-9);
  EXPECT_TRUE(s.certified);
}

TEST(Ltv, OptionsAreValidated) {
  LtvOptions o;
  EXPECT_TRUE(o.Validate().empty());
  o.window_s = 0.0;
  EXPECT_NE(o.Validate().find("ltv_window_s"), std::string::npos);
  o = LtvOptions{};
  o.window_stride_s = std::nan("");
  EXPECT_NE(o.Validate().find("ltv_window_stride_s"), std::string::npos);
}

// --- The closed loop ---------------------------------------------------------------------

FlightSpec Climb(double t_end) {
  FlightSpec f;
  f.name = "climb";
  f.aircraft = std::make_shared<const Aircraft>(testing::TwinOtter());
  f.icing.kappa = 3.0;
  f.loop.h_ref_m = 1800.0;
  f.loop.simulation.t_end_s = t_end;
  f.loop.ltv = true;
  f.controller = ArsLqrSpec{};
  return f;
}

// The variational state at the end: [h, w, q, θ, u, δe, δt], then q_cmd (sequential, with
// w_cmd undriven) or the actuator positions (what the aircraft sees).
Eigen::VectorXd FinalState(const FlightResult& r, int n, bool sequential) {
  const ClosedLoopSample& s = r.loop.samples.back();
  Eigen::VectorXd y(n);
  y.setZero();
  y.head(7) << s.base.h, s.base.w, s.base.q, s.base.theta, s.base.u, s.delta_e_cmd, s.delta_t_cmd;
  if (sequential) {
    y[7] = s.q_cmd;
  } else if (n == 9) {
    y[7] = s.base.delta_e;
    y[8] = s.base.delta_t;
  }
  return y;
}

// Φ(T, 0) of a flight against twin flights from perturbed initial conditions flying the same
// gains: ‖δy(T) − Φ·δy(0)‖ ≤ 1e-3‖δy(T)‖ for ‖δy(0)‖ ≈ 1e-6 relative.
void ExpectTwinFlightsFollowPhi(FlightSpec f) {
  const FlightResult nominal = Fly(f);
  ASSERT_EQ(nominal.status, FlightStatus::kOk) << nominal.message;
  const LtvSummary& s = nominal.loop.summary.ltv;
  ASSERT_TRUE(s.computed);
  const int n = s.n_states;
  const Mat phi = nominal.loop.ltv_transition * std::exp(nominal.loop.ltv_log_scale);
  const auto* ars = std::get_if<ArsLqrSpec>(&f.controller);
  const bool sequential = ars->options.structure == ServoStructure::kSequential;
  const Eigen::VectorXd y_nom = FinalState(nominal, n, sequential);
  const StateVector trim = nominal.trim.x;
  f.loop.replay_gains = &nominal.loop.frozen;
  // Offsets Δh, Δu, Δα, Δq, Δθ of about 1e-6 of the state's scale.
  const IcDelta deltas[3] = {{1.7e-3, 0.0, 0.0, 0.0, 0.0},
                             {0.0, 5.7e-5, 0.0, 0.0, 0.0},
                             {0.0, 0.0, 1e-6, 1e-6, 1e-6}};
  for (const IcDelta& d : deltas) {
    FlightSpec g = f;
    g.initial = InitialOffset{d, false};
    const FlightResult twin = Fly(g);
    ASSERT_EQ(twin.status, FlightStatus::kOk) << twin.message;
    const StateVector x0 = PerturbedState(trim, d, false);
    Eigen::VectorXd dy0 = Eigen::VectorXd::Zero(n);
    dy0.head(kNumStates) = x0 - trim;
    if (sequential) dy0[7] = x0[kQ] - trim[kQ];  // q_cmd starts at q
    const Eigen::VectorXd dy = FinalState(twin, n, sequential) - y_nom;
    const Eigen::VectorXd predicted = phi * dy0;
    EXPECT_LE((dy - predicted).norm(), 1e-3 * dy.norm())
        << "δy(T) = " << dy.transpose() << "\nΦδy(0) = " << predicted.transpose();
  }
}

TEST(LtvClosedLoop, PhiPredictsTwinFlights) { ExpectTwinFlightsFollowPhi(Climb(20.0)); }

TEST(LtvClosedLoop, PhiPredictsTwinFlightsSequential) {
  FlightSpec f = Climb(20.0);
  ArsLqrSpec a;
  a.options.structure = ServoStructure::kSequential;
  a.options.weights = TunedSequentialWeights();
  a.weights_preset = "tuned_sequential";
  f.controller = a;
  ExpectTwinFlightsFollowPhi(f);
}

TEST(LtvClosedLoop, PhiPredictsTwinFlightsWithActuators) {
  FlightSpec f = Climb(20.0);
  f.plant.actuators.elevator.tau_s = 0.05;
  f.plant.actuators.throttle.tau_s = 0.5;
  ExpectTwinFlightsFollowPhi(f);
}

TEST(LtvClosedLoop, TheFlightIsTheSameWithTheAnalysisOn) {
  FlightSpec f = Climb(30.0);
  const FlightResult on = Fly(f);
  f.loop.ltv = false;
  const FlightResult off = Fly(f);
  ASSERT_EQ(on.loop.samples.size(), off.loop.samples.size());
  EXPECT_EQ(on.loop.summary.cost_J, off.loop.summary.cost_J);
  for (std::size_t i = 0; i < on.loop.samples.size(); ++i) {
    EXPECT_EQ(on.loop.samples[i].base.h, off.loop.samples[i].base.h);
    EXPECT_EQ(on.loop.samples[i].delta_e_cmd, off.loop.samples[i].delta_e_cmd);
  }
  EXPECT_FALSE(off.loop.summary.ltv.computed);
}

TEST(LtvClosedLoop, MeanTraceIsTheTimeAverageOfTheTrace) {
  // tr J at each redesign independently: the sum of the coupled spectrum (central differences
  // of the closed-loop field, ClosedLoopOptions::coupled_spectrum) at that frozen time.
  FlightSpec f = Climb(60.0);
  f.loop.coupled_spectrum = true;
  const FlightResult r = Fly(f);
  ASSERT_EQ(r.status, FlightStatus::kOk) << r.message;
  double sum = 0.0;
  int n = 0;
  for (const FrozenRecord& rec : r.loop.frozen) {
    double tr = 0.0;
    for (int i = 0; i < rec.coupled_eigenvalues.size(); ++i) tr += rec.coupled_eigenvalues[i].real();
    sum += tr;
    ++n;
  }
  const double mean = r.loop.summary.ltv.mean_trace;
  EXPECT_NEAR(mean, sum / n, 2e-3 * std::abs(mean));
  // Liouville: ln |det Φ(T, 0)| = ∫ tr J dt up to the integration's error, which falls as the
  // RK4 sub-steps shrink (|λh| ≤ 1 leaves 0.6 % on the 28 rad/s servo poles, ≤ 0.2 leaves ~1e-5).
  EXPECT_NEAR(mean, r.loop.summary.ltv.log_det / 60.0, 1e-2 * std::abs(mean));
  f.loop.rk4_max_eig_step = 0.2;
  const FlightResult fine = Fly(f);
  ASSERT_EQ(fine.status, FlightStatus::kOk) << fine.message;
  const LtvSummary& s = fine.loop.summary.ltv;
  EXPECT_NEAR(s.mean_trace, s.log_det / 60.0, 1e-4 * std::abs(s.mean_trace));
}

TEST(LtvClosedLoop, TheCertificateBoundsEveryWindow) {
  const FlightResult r = Fly(Climb(60.0));
  ASSERT_EQ(r.status, FlightStatus::kOk) << r.message;
  const LtvSummary& s = r.loop.summary.ltv;
  ASSERT_TRUE(s.computed);
  EXPECT_EQ(s.n_states, 7);
  EXPECT_NEAR(s.t_end_s, 60.0, 1e-9);
  ASSERT_EQ(r.loop.ltv_windows.size(), 51u);
  for (const LtvWindow& w : r.loop.ltv_windows) {
    EXPECT_LE(w.log_growth, std::log(s.bound_constant) + s.rate_bound * 10.0 + 1e-9) << w.t_s;
  }
  EXPECT_LE(s.growth_exponent * s.t_end_s,
            std::log(s.bound_constant) + s.rate_bound * s.t_end_s + 1e-9);
  EXPECT_EQ(s.certified, s.rate_bound < 0.0);
  EXPECT_GE(s.bound_constant, 1.0);
}

}  // namespace
}  // namespace icestab
