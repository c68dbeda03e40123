// SPDX-License-Identifier: GPL-3.0-or-later
// Fly(): one flight from a FlightSpec — validation as statuses, fresh controller state per
// flight, the same numbers as the loop functions it calls.
#include "icestab/sim/flight.hpp"

#include <cmath>
#include <memory>
#include <stdexcept>

#include <gtest/gtest.h>

#include "support/test_aircraft.hpp"

namespace icestab {
namespace {

using testing::TwinOtter;

FlightSpec ClimbAtKappa(double kappa) {
  FlightSpec f;
  f.name = "climb";
  f.aircraft = std::make_shared<const Aircraft>(TwinOtter());
  f.icing.kappa = kappa;
  f.loop.h_ref_m = 1800.0;
  f.loop.simulation.t_end_s = 20.0;
  ArsLqrSpec a;
  a.options.weights = PaperClimbWeights();
  a.weights_preset = "paper_climb";
  f.controller = a;
  return f;
}

TEST(Flight, ControllerNamesAreTheFileNames) {
  EXPECT_EQ(ControllerName(OpenLoopSpec{}), "open_loop");
  EXPECT_EQ(ControllerName(ArsLqrSpec{}), "ars_lqr");
  EXPECT_EQ(ControllerName(AnNdiSpec{}), "an_ndi");
}

TEST(Flight, BadInputIsAStatusWithTheProblemNotACrash) {
  FlightSpec no_aircraft;
  FlightResult r = Fly(no_aircraft);
  EXPECT_EQ(r.status, FlightStatus::kBadInput);
  EXPECT_EQ(r.message, "no aircraft");

  FlightSpec short_run = ClimbAtKappa(1.0);
  short_run.loop.simulation.t_end_s = 0.01;  // shorter than one 0.1 s step
  r = Fly(short_run);
  EXPECT_EQ(r.status, FlightStatus::kBadInput);
  EXPECT_NE(r.message.find("t_end"), std::string::npos) << r.message;

  FlightSpec zero_n = ClimbAtKappa(1.0);
  zero_n.loop.steps = 0;
  EXPECT_EQ(Fly(zero_n).status, FlightStatus::kBadInput);

  FlightSpec bad_ice = ClimbAtKappa(5.0);  // outside [1, 3] without allow_extrapolation
  r = Fly(bad_ice);
  EXPECT_EQ(r.status, FlightStatus::kBadInput);
  EXPECT_EQ(r.message.rfind("icing: ", 0), 0u) << r.message;

  FlightSpec bad_ndi = ClimbAtKappa(1.0);
  AnNdiSpec n;
  n.substeps = 0;
  bad_ndi.controller = n;
  r = Fly(bad_ndi);
  EXPECT_EQ(r.status, FlightStatus::kBadInput);
  EXPECT_NE(r.message.find("substeps"), std::string::npos) << r.message;

  FlightSpec nan_offset = ClimbAtKappa(1.0);
  nan_offset.initial = InitialOffset{{0.0, std::nan(""), 0.0, 0.0, 0.0}, false};
  EXPECT_EQ(Fly(nan_offset).status, FlightStatus::kBadInput);
}

TEST(Flight, ImpossibleTrimEndsTheFlightTrimFailed) {
  FlightSpec f = ClimbAtKappa(1.0);
  f.trim.airspeed_mps = 250.0;  // beyond full throttle
  const FlightResult r = Fly(f);
  EXPECT_EQ(r.status, FlightStatus::kTrimFailed);
  EXPECT_EQ(ToString(r.status), "trim_failed");
  EXPECT_EQ(r.message.rfind("trim ", 0), 0u) << r.message;
  EXPECT_EQ(r.loop.summary.status, FlightStatus::kTrimFailed);  // the summary agrees
  EXPECT_EQ(r.loop.summary.message, r.message);
  EXPECT_TRUE(r.loop.samples.empty());
}

TEST(Flight, LoopFunctionsRejectBadOptionsWithoutSimulating) {
  const testing::TrimStart s;
  const IcingModel ice = testing::TwinOtterIce(1.0);
  ClosedLoopOptions o;
  o.steps = 0;
  Linearization clean;
  Linearize(TwinOtter(), TwinOtter().aero, s.trim.x, s.trim.u, &clean);
  ArsLqrController c(ArsLqrOptions{}, clean.A, clean.B);
  const ClosedLoopResult lqr = SimulateArsLqr(TwinOtter(), ice, s.x0, s.trim.u, &c, o);
  EXPECT_EQ(lqr.summary.status, FlightStatus::kBadInput);
  EXPECT_EQ(ToString(lqr.summary.status), "bad_input");
  EXPECT_TRUE(lqr.samples.empty());
  const AnNdiResult ndi =
      SimulateAnNdi(TwinOtter(), ice, s.x0, s.trim.u, PaperClimbAnNdi(), ClosedLoopOptions{}, 0);
  EXPECT_EQ(ndi.loop.summary.status, FlightStatus::kBadInput);
  SimulationOptions sim;
  sim.dt_s = -1.0;
  const OpenLoopResult open = SimulateOpenLoop(TwinOtter(), ice, s.x0, s.trim.u, sim);
  EXPECT_EQ(open.status, FlightStatus::kBadInput);
  EXPECT_TRUE(open.samples.empty());
}

// The constructors that take options cannot return a status: they throw (an assert would be
// compiled out of the Release build).
TEST(Flight, ConstructorsRejectBadOptionsInReleaseBuildsToo) {
  IcingSchedule ice;
  ice.kappa = 7.0;
  EXPECT_THROW(IcingModel(TwinOtter(), ice), std::invalid_argument);
  const testing::TrimStart s;
  Linearization clean;
  Linearize(TwinOtter(), TwinOtter().aero, s.trim.x, s.trim.u, &clean);
  ArsLqrOptions lqr;
  lqr.lambda.gain = -1.0;
  EXPECT_THROW(ArsLqrController(lqr, clean.A, clean.B), std::invalid_argument);
  AnNdiOptions ndi = PaperClimbAnNdi();
  ndi.gamma = -1.0;
  EXPECT_THROW(AnNdiController(TwinOtter(), ndi, s.trim.x), std::invalid_argument);
}

// A reused ArsLqrController carried its warm start (and extrapolation history) into the next
// run; Fly builds the controller afresh, so a flight's result does not depend on what flew
// before it.
TEST(Flight, NothingIsCarriedFromOneFlightToTheNext) {
  const FlightSpec a = ClimbAtKappa(3.0);
  const FlightSpec b = ClimbAtKappa(1.5);
  const FlightResult first = Fly(a);
  ASSERT_EQ(first.status, FlightStatus::kOk) << first.message;
  const FlightResult other = Fly(b);
  ASSERT_EQ(other.status, FlightStatus::kOk) << other.message;
  EXPECT_NE(other.loop.summary.cost_J, first.loop.summary.cost_J);
  const FlightResult again = Fly(a);
  EXPECT_EQ(again.loop.summary.cost_J, first.loop.summary.cost_J);  // bit for bit
  EXPECT_EQ(again.loop.summary.max_cl_abscissa, first.loop.summary.max_cl_abscissa);
  ASSERT_EQ(again.loop.frozen.size(), first.loop.frozen.size());
  for (std::size_t i = 0; i < first.loop.frozen.size(); ++i) {
    ASSERT_EQ(again.loop.frozen[i].design.K, first.loop.frozen[i].design.K) << i;
  }
}

// What Fly does by hand: trim, ice, linearize, a fresh controller, the closed loop.
TEST(Flight, ArsLqrFlightEqualsTheLoopItCalls) {
  const FlightSpec f = ClimbAtKappa(2.0);
  const FlightResult r = Fly(f);
  ASSERT_EQ(r.status, FlightStatus::kOk) << r.message;
  const testing::TrimStart s;
  Linearization clean;
  Linearize(TwinOtter(), TwinOtter().aero, s.trim.x, s.trim.u, &clean);
  ArsLqrController c(std::get<ArsLqrSpec>(f.controller).options, clean.A, clean.B);
  ClosedLoopOptions o = f.loop;
  o.alpha_trim_rad = s.trim.alpha_rad;
  IcingSchedule schedule;
  schedule.kappa = 2.0;
  const ClosedLoopResult direct =
      SimulateArsLqr(TwinOtter(), IcingModel(TwinOtter(), schedule), s.x0, s.trim.u, &c, o);
  EXPECT_EQ(r.loop.summary.cost_J, direct.summary.cost_J);
  EXPECT_EQ(r.loop.summary.metrics.iae_h, direct.summary.metrics.iae_h);
  ASSERT_EQ(r.loop.samples.size(), direct.samples.size());
  EXPECT_EQ(r.loop.samples.back().base.h, direct.samples.back().base.h);
}

TEST(Flight, OpenLoopSummaryIsTheDriftFromTheTrim) {
  FlightSpec f = ClimbAtKappa(3.0);
  f.controller = OpenLoopSpec{};
  const FlightResult r = Fly(f);
  ASSERT_EQ(r.status, FlightStatus::kOk) << r.message;
  const testing::TrimStart s;
  const OpenLoopResult direct = SimulateOpenLoop(
      TwinOtter(), testing::TwinOtterIce(3.0), s.x0, s.trim.u, f.loop.simulation);
  ASSERT_EQ(r.loop.samples.size(), direct.samples.size());
  double max_dh = 0.0;
  for (std::size_t k = 0; k < direct.samples.size(); ++k) {
    ASSERT_EQ(r.loop.samples[k].base.h, direct.samples[k].h) << k;
    max_dh = std::max(max_dh, std::abs(direct.samples[k].h - s.trim.x[kH]));
  }
  EXPECT_EQ(r.loop.summary.max_abs_h_err_m, max_dh);
  EXPECT_GT(max_dh, 1.0);  // the iced aircraft drifts (paper Fig. 9)
  EXPECT_EQ(r.loop.summary.cost_J, 0.0);
  EXPECT_TRUE(r.loop.frozen.empty());
}

TEST(Flight, InitialOffsetStartsFromThePerturbedTrim) {
  FlightSpec f = ClimbAtKappa(1.0);
  f.controller = OpenLoopSpec{};
  f.initial = InitialOffset{{2.0, -1.0, 0.01, 0.001, -0.002}, false};
  const FlightResult r = Fly(f);
  ASSERT_FALSE(r.loop.samples.empty());
  const TimeSample& s0 = r.loop.samples.front().base;
  const StateVector x = PerturbedState(r.trim.x, f.initial->delta, false);
  EXPECT_EQ(s0.h, r.trim.x[kH] + 2.0);
  EXPECT_EQ(s0.u, r.trim.x[kU] - 1.0);
  EXPECT_NEAR(s0.alpha, r.trim.alpha_rad + 0.01, 1e-12);
  EXPECT_EQ(s0.w, x[kW]);
  EXPECT_EQ(s0.q, 0.001);
  // Δw instead of Δα.
  f.initial = InitialOffset{{0.0, 0.0, 0.5, 0.0, 0.0}, true};
  EXPECT_EQ(Fly(f).loop.samples.front().base.w, r.trim.x[kW] + 0.5);
}

TEST(Flight, AnNdiFlightRecordsItsDiagnostics) {
  FlightSpec f = ClimbAtKappa(3.0);
  f.controller = AnNdiSpec{};
  const FlightResult r = Fly(f);
  ASSERT_EQ(r.status, FlightStatus::kOk) << r.message;
  EXPECT_EQ(r.an_ndi.size(), r.loop.samples.size());
  EXPECT_TRUE(r.loop.frozen.empty());
  EXPECT_GT(r.loop.summary.max_weight_norm, 0.0);
}

}  // namespace
}  // namespace icestab
