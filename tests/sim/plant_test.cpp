// SPDX-License-Identifier: GPL-3.0-or-later
// The plant apart from the design model (docs/plant.md): what a redesign linearizes, what the
// true frozen-time loop is, and the plant's actuators, sensors and gusts — each against an
// independent computation (the model's own Jacobians at the recorded state, finite differences
// of the implemented closed-loop field, the integral action's steady state, the rate bound).
#include <algorithm>
#include <cmath>
#include <complex>
#include <memory>
#include <vector>

#include <gtest/gtest.h>

#include "icestab/model/plant.hpp"
#include "icestab/sim/flight.hpp"
#include "support/alloc_counter.hpp"
#include "support/test_aircraft.hpp"

namespace icestab {
namespace {

using testing::TwinOtter;

// fig11's "full" climb at κ = 3 (Table 8 cruise weights), shortened.
FlightSpec Climb(double t_end_s = 40.0) {
  FlightSpec f;
  f.name = "climb";
  f.aircraft = std::make_shared<const Aircraft>(TwinOtter());
  f.icing.kappa = 3.0;
  f.loop.h_ref_m = 1800.0;
  f.loop.simulation.t_end_s = t_end_s;
  f.controller = ArsLqrSpec{};
  return f;
}

FlightSpec WithDesign(FlightSpec f, const DesignModelSpec& dm) {
  std::get<ArsLqrSpec>(f.controller).design_model = dm;
  return f;
}

// The recorded sample at time t (the redesign at t is at the state of that sample).
const ClosedLoopSample& SampleAt(const FlightResult& r, double t) {
  for (const ClosedLoopSample& s : r.loop.samples) {
    if (std::abs(s.base.t - t) < 1e-9) return s;
  }
  ADD_FAILURE() << "no sample at t = " << t;
  return r.loop.samples.front();
}

// The loop-plant block of the design's Ā (full structure: outputs h, u, then the 5 states).
StateMatrix DesignA(const LoopDesign& d) { return d.Abar.bottomRightCorner<5, 5>(); }

std::vector<std::complex<double>> Sorted(std::vector<std::complex<double>> v) {
  std::sort(v.begin(), v.end(), [](auto a, auto b) {
    return a.real() != b.real() ? a.real() < b.real() : a.imag() < b.imag();
  });
  return v;
}

template <typename Eig>
std::vector<std::complex<double>> ToVector(const Eig& e) {
  std::vector<std::complex<double>> v;
  for (int i = 0; i < e.size(); ++i) v.push_back(e[i]);
  return Sorted(v);
}

// Each a has a b within tol·max(1, |a|) (a greedy matching of two spectra).
void ExpectSameSpectrum(std::vector<std::complex<double>> a, std::vector<std::complex<double>> b,
                        double tol, const char* what) {
  ASSERT_EQ(a.size(), b.size()) << what;
  for (const auto& x : a) {
    auto best = std::min_element(b.begin(), b.end(), [&](auto p, auto q) {
      return std::abs(p - x) < std::abs(q - x);
    });
    EXPECT_LT(std::abs(*best - x), tol * std::max(1.0, std::abs(x))) << what << ": " << x;
    b.erase(best);
  }
}

TEST(DesignModel, IceNoneLinearizesTheCleanAircraftAtTheRecordedState) {
  DesignModelSpec none;
  none.ice = DesignIce::kNone;
  const FlightResult r = Fly(WithDesign(Climb(), none));
  ASSERT_EQ(r.status, FlightStatus::kOk) << r.message;
  const IcingModel ice(TwinOtter(), Climb().icing);
  int checked = 0;
  for (const FrozenRecord& f : r.loop.frozen) {
    if (f.t < 10.0) continue;  // ice has grown: clean and iced Jacobians differ
    const ClosedLoopSample& s = SampleAt(r, f.t);
    const StateVector x(s.base.h, s.base.w, s.base.q, s.base.theta, s.base.u);
    const ControlVector u(s.delta_e_cmd, s.delta_t_cmd);
    Linearization clean, iced;
    Linearize(TwinOtter(), TwinOtter().aero, x, u, &clean);
    Linearize(TwinOtter(), ice.At(f.t), x, u, &iced);
    const StateMatrix A = DesignA(f.design);
    EXPECT_LT((A - clean.A).norm(), 1e-12 * clean.A.norm()) << "t = " << f.t;
    EXPECT_GT((A - iced.A).norm(), 1e-4 * iced.A.norm()) << "t = " << f.t;
    // The true loop is the plant's: its Jacobians at the same point are the iced ones.
    EXPECT_TRUE(f.true_loop.computed);
    const StateMatrix At = f.true_loop.Abar_plant.bottomRightCorner<5, 5>();
    EXPECT_LT((At - iced.A).norm(), 1e-12 * iced.A.norm()) << "t = " << f.t;
    ++checked;
  }
  EXPECT_GT(checked, 50);
}

TEST(DesignModel, ExactDesignLinearizesTheIcedPlant) {
  const FlightResult r = Fly(Climb());
  ASSERT_EQ(r.status, FlightStatus::kOk) << r.message;
  const IcingModel ice(TwinOtter(), Climb().icing);
  for (const FrozenRecord& f : r.loop.frozen) {
    const ClosedLoopSample& s = SampleAt(r, f.t);
    const StateVector x(s.base.h, s.base.w, s.base.q, s.base.theta, s.base.u);
    Linearization iced;
    Linearize(TwinOtter(), ice.At(f.t), x, ControlVector(s.delta_e_cmd, s.delta_t_cmd), &iced);
    EXPECT_LT((DesignA(f.design) - iced.A).norm(), 1e-12 * iced.A.norm()) << f.t;
    EXPECT_FALSE(f.true_loop.computed);  // the plant is the design model: believed = true
  }
}

TEST(DesignModel, EstimatedWithFactorOneAndNoDelayFliesBitForBitAsExact) {
  DesignModelSpec est;
  est.ice = DesignIce::kEstimated;
  const FlightResult a = Fly(Climb());
  const FlightResult b = Fly(WithDesign(Climb(), est));
  ASSERT_EQ(a.loop.samples.size(), b.loop.samples.size());
  for (std::size_t k = 0; k < a.loop.samples.size(); ++k) {
    const TimeSample &p = a.loop.samples[k].base, &q = b.loop.samples[k].base;
    ASSERT_EQ(p.h, q.h);
    ASSERT_EQ(p.u, q.u);
    ASSERT_EQ(p.delta_e, q.delta_e);
    ASSERT_EQ(a.loop.samples[k].ice_believed, b.loop.samples[k].ice_believed);
  }
  ASSERT_EQ(a.loop.frozen.size(), b.loop.frozen.size());
  for (std::size_t k = 0; k < a.loop.frozen.size(); ++k) {
    EXPECT_EQ(a.loop.frozen[k].design.K, b.loop.frozen[k].design.K);
    EXPECT_EQ(b.loop.frozen[k].true_loop.computed, false);  // Jacobians equal bit for bit
  }
  EXPECT_EQ(a.loop.summary.cost_J, b.loop.summary.cost_J);
}

TEST(DesignModel, DelayedEstimateLagsThePlantsIceFraction) {
  DesignModelSpec est;
  est.ice = DesignIce::kEstimated;
  est.delay_s = 10.0;
  est.kappa_factor = 0.5;
  const FlightResult r = Fly(WithDesign(Climb(), est));
  ASSERT_EQ(r.status, FlightStatus::kOk) << r.message;
  const IcingModel ice(TwinOtter(), Climb().icing);
  for (const ClosedLoopSample& s : r.loop.samples) {
    EXPECT_DOUBLE_EQ(s.base.ice, ice.Fraction(s.base.t));
    EXPECT_DOUBLE_EQ(s.ice_believed, ice.Fraction(s.base.t - 10.0));
  }
  // κ̂ = 0.5κ: the design's coefficients at t are the plant's law at 1.5 and s(t − 10).
  IcingSchedule believed = Climb().icing;
  believed.kappa = 1.5;
  const IcingModel hat(TwinOtter(), believed);
  const FrozenRecord& f = r.loop.frozen.back();
  const ClosedLoopSample& s = SampleAt(r, f.t);
  const StateVector x(s.base.h, s.base.w, s.base.q, s.base.theta, s.base.u);
  Linearization lin;
  Linearize(TwinOtter(), hat.At(f.t - 10.0), x, ControlVector(s.delta_e_cmd, s.delta_t_cmd), &lin);
  EXPECT_LT((DesignA(f.design) - lin.A).norm(), 1e-12 * lin.A.norm());
}

TEST(TrueLoop, ClosingTheDesignAroundItsOwnModelGivesTheBelievedSpectrum) {
  // CloseAroundPlant (an EigenSolver on the augmented closed loop) against the CARE's own
  // closed-loop eigenvalues, for the design model's Jacobians and for the sequential loops.
  const testing::TrimStart s;
  const IcingModel ice = testing::TwinOtterIce(3.0);
  for (ServoStructure structure : {ServoStructure::kFull, ServoStructure::kSequential}) {
    ArsLqrOptions o;
    o.structure = structure;
    if (structure == ServoStructure::kSequential) o.weights = TunedSequentialWeights();
    Linearization clean, iced;
    Linearize(TwinOtter(), TwinOtter().aero, s.trim.x, s.trim.u, &clean);
    ArsLqrController c(o, clean.A, clean.B);
    Linearize(TwinOtter(), ice.At(60.0), s.trim.x, s.trim.u, &iced);
    ASSERT_TRUE(c.Redesign(iced.A, iced.B));
    for (int l = 0; l < c.loops(); ++l) {
      TrueLoop t;
      c.CloseAroundPlant(l, iced.A, iced.B, {0.0, 0.0}, &t);
      const LoopDesign& d = c.design(l);
      EXPECT_TRUE(t.computed);
      EXPECT_EQ(t.Abar_plant, TrueLoopMatrix(d.Abar));
      ExpectSameSpectrum(ToVector(t.eigenvalues), ToVector(d.eig_closed), 1e-8, "loop");
      EXPECT_NEAR(t.abscissa, d.closed_abscissa, 1e-8 * std::max(1.0, std::abs(d.closed_abscissa)));
      EXPECT_NEAR(t.certificate_margin, d.certificate_margin,
                  1e-8 * std::max(1.0, std::abs(d.certificate_margin)));
    }
  }
}

// The true loop against finite differences of the implemented closed-loop field (the coupled
// spectrum, the plant's field as integrated): with a wrong design model, and with actuators.
void ExpectTrueLoopIsTheFlownLoop(FlightSpec f, int expected_order) {
  f.loop.coupled_spectrum = true;
  const FlightResult r = Fly(f);
  ASSERT_EQ(r.status, FlightStatus::kOk) << r.message;
  int checked = 0;
  for (const FrozenRecord& rec : r.loop.frozen) {
    if (rec.t < 10.0 || !rec.true_loop.computed) continue;
    ASSERT_EQ(rec.true_loop.eigenvalues.size(), expected_order);
    // The coupled field drops no state here; it has the same order as the augmented loop.
    ExpectSameSpectrum(ToVector(rec.true_loop.eigenvalues), ToVector(rec.coupled_eigenvalues),
                       2e-4, "true loop vs finite differences of the flown field");
    ++checked;
  }
  EXPECT_GT(checked, 50);
}

TEST(TrueLoop, WithADesignModelThatKnowsNoIceIsTheFlownLoop) {
  DesignModelSpec none;
  none.ice = DesignIce::kNone;
  ExpectTrueLoopIsTheFlownLoop(WithDesign(Climb(), none), 7);
}

TEST(TrueLoop, WithActuatorLagsIsTheFlownLoop) {
  FlightSpec f = Climb();
  f.plant.actuators.elevator.tau_s = 0.05;
  f.plant.actuators.throttle.tau_s = 1.0;
  ExpectTrueLoopIsTheFlownLoop(f, 9);
}

TEST(TrueLoop, ADesignThatModelsTheActuatorsBelievesTheFlownLoop) {
  // The design model with the plant's lags: its own loop (9 states, ȧ in z̄) is the flown one,
  // the finite differences of the implemented field say, and the true loop is the believed.
  FlightSpec f = Climb();
  f.plant.actuators.elevator.tau_s = 0.05;
  f.plant.actuators.throttle.tau_s = 1.0;
  DesignModelSpec dm;
  dm.actuators = true;
  f = WithDesign(f, dm);
  f.loop.coupled_spectrum = true;
  const FlightResult r = Fly(f);
  ASSERT_EQ(r.status, FlightStatus::kOk) << r.message;
  int checked = 0;
  for (const FrozenRecord& rec : r.loop.frozen) {
    ASSERT_EQ(rec.design.eig_closed.size(), 9);
    EXPECT_FALSE(rec.true_loop.computed);
    if (rec.t < 10.0) continue;
    ExpectSameSpectrum(ToVector(rec.design.eig_closed), ToVector(rec.coupled_eigenvalues), 2e-4,
                       "believed loop with actuators vs finite differences of the flown field");
    ++checked;
  }
  EXPECT_GT(checked, 50);
  // Without the actuators in the design the believed loop has 7 states and is not the flown.
  FlightSpec g = f;
  std::get<ArsLqrSpec>(g.controller).design_model.actuators = false;
  const FlightResult q = Fly(g);
  ASSERT_EQ(q.status, FlightStatus::kOk) << q.message;
  EXPECT_EQ(q.loop.frozen.back().design.eig_closed.size(), 7);
  EXPECT_TRUE(q.loop.frozen.back().true_loop.computed);
  // A design model with actuators but a plant without them is refused.
  FlightSpec h = WithDesign(Climb(), dm);
  EXPECT_EQ(Fly(h).status, FlightStatus::kBadInput);
}

TEST(Actuators, TheSurfaceLagsTheCommandAndRespectsItsRateLimit) {
  FlightSpec f = Climb(20.0);
  f.plant.actuators.elevator.tau_s = 0.1;
  f.plant.actuators.elevator.rate_limit = 2.0 * std::numbers::pi / 180.0;  // 2 deg/s
  const FlightResult r = Fly(f);
  ASSERT_NE(r.status, FlightStatus::kBadInput) << r.message;
  ASSERT_GT(r.loop.samples.size(), 100u) << r.message;
  const double dt = f.loop.simulation.dt_s;
  bool lagged = false;
  for (std::size_t k = 1; k < r.loop.samples.size(); ++k) {
    const ClosedLoopSample &a = r.loop.samples[k - 1], &b = r.loop.samples[k];
    EXPECT_LE(std::abs(b.base.delta_e - a.base.delta_e), f.plant.actuators.elevator.rate_limit * dt * (1 + 1e-9))
        << "t = " << b.base.t;
    lagged = lagged || std::abs(b.base.delta_e - b.delta_e_cmd) > 1e-4;
    // No throttle actuator: the throttle is the command.
    EXPECT_EQ(b.base.delta_t, b.delta_t_cmd);
  }
  EXPECT_TRUE(lagged);
}

TEST(Sensors, AnAltitudeBiasMovesTheTrueSteadyStateByMinusTheBias) {
  // Integral action drives the measured h to h_ref: the true h settles at h_ref − bias.
  FlightSpec f = Climb(100.0);
  f.icing.kappa = 1.0;
  f.plant.sensors.bias[kH] = 2.0;
  const FlightResult r = Fly(f);
  ASSERT_EQ(r.status, FlightStatus::kOk) << r.message;
  FlightSpec unbiased = Climb(100.0);
  unbiased.icing.kappa = 1.0;
  const FlightResult clean = Fly(unbiased);
  ASSERT_EQ(clean.status, FlightStatus::kOk) << clean.message;
  EXPECT_NEAR(r.loop.summary.final_h_err_m - clean.loop.summary.final_h_err_m, -2.0, 0.02);
}

TEST(Sensors, NoiseIsDeterministicPerSeed) {
  FlightSpec f = Climb(10.0);
  f.plant.sensors.sigma[kQ] = 0.001;
  f.plant.sensors.rate_sigma[kW] = 0.01;
  f.plant.noise_seed = 5;
  const FlightResult a = Fly(f), b = Fly(f);
  f.plant.noise_seed = 6;
  const FlightResult c = Fly(f);
  EXPECT_EQ(a.loop.summary.cost_J, b.loop.summary.cost_J);
  EXPECT_NE(a.loop.summary.cost_J, c.loop.summary.cost_J);
  EXPECT_NE(a.loop.summary.cost_J, Fly(Climb(10.0)).loop.summary.cost_J);
}

TEST(Turbulence, GustsReachTheTimeSeriesWithTheirIntensity) {
  FlightSpec f = Climb(100.0);
  f.plant.turbulence.enabled = true;
  f.plant.turbulence.intensity = TurbulenceIntensity::kGivenSigma;
  f.plant.turbulence.sigma_mps = 1.5;
  f.plant.noise_seed = 11;
  const FlightResult r = Fly(f);
  ASSERT_EQ(r.status, FlightStatus::kOk) << r.message;
  double sum2 = 0.0;
  for (const ClosedLoopSample& s : r.loop.samples) sum2 += s.w_gust * s.w_gust;
  const double rms = std::sqrt(sum2 / r.loop.samples.size());
  // 100 s of a process with T_w = L/V ≈ 9 s: a loose band around σ_w (the spectra themselves
  // are tested in tests/model/turbulence_test.cpp).
  EXPECT_GT(rms, 0.4 * 1.5);
  EXPECT_LT(rms, 2.0 * 1.5);
  EXPECT_EQ(Fly(f).loop.summary.cost_J, r.loop.summary.cost_J);
  EXPECT_NE(r.loop.summary.cost_J, Fly(Climb(100.0)).loop.summary.cost_J);
  // The plant's Jacobians in the gust differ from the design's: the true loop is computed.
  EXPECT_TRUE(r.loop.frozen.back().true_loop.computed);
}

TEST(Dispersions, DesignModelOfTheNominalAircraftStartsFromThePlantsTrim) {
  FlightSpec f = Climb(30.0);
  f.plant.dispersion.aero_factor[Aero::kCmalpha] = 1.1;
  f.plant.dispersion.mass_factor = 1.05;
  const FlightResult r = Fly(f);
  ASSERT_EQ(r.status, FlightStatus::kOk) << r.message;
  const Aircraft plant = DispersedAircraft(TwinOtter(), f.plant.dispersion);
  const TrimResult t = Trim(plant, plant.aero, f.trim);
  EXPECT_EQ(r.trim.x, t.x);  // the flight starts trimmed on the plant
  EXPECT_TRUE(r.loop.frozen.back().true_loop.computed);  // the design is the nominal aircraft
  DesignModelSpec knows;
  knows.aero = DesignAero::kPlant;
  const FlightResult k = Fly(WithDesign(f, knows));
  EXPECT_FALSE(k.loop.frozen.back().true_loop.computed);  // it knows the plant exactly
}

TEST(Plant, StepsAndRedesignsAllocateNothingWithEverythingOn) {
  // The allocations of a whole flight with every plant effect, a wrong design model, the
  // margins and the time-varying analysis on do not depend on its length: the per-run setup
  // allocates, steps and redesigns (plant Jacobians, true loops, margins, the closed-loop
  // Jacobians at every RK4 stage, the transition matrix, windows and certificate) do not.
  std::size_t counts[2];
  for (int i = 0; i < 2; ++i) {
    FlightSpec f = Climb(i == 0 ? 20.0 : 60.0);
    DesignModelSpec dm;
    dm.ice = DesignIce::kEstimated;
    dm.kappa_factor = 0.5;
    dm.delay_s = 10.0;
    f = WithDesign(f, dm);
    f.plant.dispersion.aero_factor[Aero::kCmalpha] = 1.1;
    f.plant.actuators.elevator.tau_s = 0.05;
    f.plant.actuators.throttle.tau_s = 1.0;
    f.plant.sensors.sigma[kQ] = 1e-4;
    f.plant.turbulence.enabled = true;
    f.plant.turbulence.intensity = TurbulenceIntensity::kLight;
    f.loop.margins = true;
    f.loop.ltv = true;
    f.loop.record_time_series = false;  // the buffers' sizes depend on the length
    f.loop.record_frozen = false;
    const testing::AllocationScope scope;
    const FlightResult r = Fly(f);
    counts[i] = scope.count();
    ASSERT_EQ(r.status, FlightStatus::kOk) << r.message;
    ASSERT_TRUE(r.loop.summary.ltv.computed);
    // 11 (resp. 51) windows of 10 s every 1 s: the records grow, their allocations do not.
    EXPECT_EQ(r.loop.ltv_windows.size(), i == 0 ? 11u : 51u);
  }
  EXPECT_EQ(counts[0], counts[1]);
}

TEST(Plant, BadSpecsAreBadInput) {
  FlightSpec f = Climb(10.0);
  f.plant.actuators.elevator.rate_limit = 1.0;  // without a lag
  EXPECT_EQ(Fly(f).status, FlightStatus::kBadInput);
  f = Climb(10.0);
  f.plant.sensors.sigma[kH] = -1.0;
  EXPECT_EQ(Fly(f).status, FlightStatus::kBadInput);
  f = Climb(10.0);
  f.plant.dispersion.mass_factor = 0.0;
  EXPECT_EQ(Fly(f).status, FlightStatus::kBadInput);
  DesignModelSpec dm;
  dm.delay_s = 3.0;  // needs ice = "estimated"
  EXPECT_EQ(Fly(WithDesign(Climb(10.0), dm)).status, FlightStatus::kBadInput);
  FlightSpec open = Climb(10.0);
  open.controller = OpenLoopSpec{};
  open.plant.turbulence.enabled = true;
  EXPECT_EQ(Fly(open).status, FlightStatus::kBadInput);
}

TEST(Plant, AnNdiFliesThePlantWithItsNominalModel) {
  FlightSpec f = Climb(30.0);
  f.controller = AnNdiSpec{};
  const FlightResult base = Fly(f);
  ASSERT_EQ(base.status, FlightStatus::kOk) << base.message;
  ASSERT_EQ(base.loop.samples.size(), 301u);
  f.plant.actuators.elevator.tau_s = 0.05;
  f.plant.turbulence.enabled = true;
  f.plant.noise_seed = 3;
  const FlightResult r = Fly(f);
  EXPECT_NE(r.loop.summary.cost_J, base.loop.summary.cost_J);
  bool gust = false;
  for (const ClosedLoopSample& s : r.loop.samples) gust = gust || s.w_gust != 0.0;
  EXPECT_TRUE(gust);
}

}  // namespace
}  // namespace icestab
