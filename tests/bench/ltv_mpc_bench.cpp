// SPDX-License-Identifier: GPL-3.0-or-later
// LTV-MPC benchmarks (issue 16; docs/performance.md, "LTV-MPC"): one MPC step at Np = 30 (the
// QP warm-started from the previous step, the state moving along a closed-loop trajectory),
// one redesign (servo model, Λ, Van Loan, DARE), and a whole 100 s MPC climb through Fly().
// The last argument of the step and the climb is the QP's form (0 augmented, 1 normal
// equations, 2 condensed — the default: docs/qp.md, "KKT forms").
#include <benchmark/benchmark.h>

#include <cstdint>
#include <memory>
#include <vector>

#include "bench_flight.hpp"
#include "icestab/control/ltv_mpc.hpp"
#include "icestab/sim/flight.hpp"

namespace icestab {
namespace {

const bench::Flight& TheFlight() {
  static const bench::Flight f;
  return f;
}

// The augmented states of a 100 s MPC climb at κ = 3 (from its time series), for the steps.
struct StepData {
  std::vector<LoopVector> z;
  std::vector<ControlVector> delta;
  Linearization iced;
};

// The benchmarks' last argument: 0 augmented, 1 normal equations, 2 condensed (the LTV-MPC's
// default; docs/controller.md, "How the QP is solved").
QpKktForm FormOf(int64_t arg) {
  return arg == 0   ? QpKktForm::kAugmented
         : arg == 1 ? QpKktForm::kNormalEquations
                    : QpKktForm::kCondensed;
}

// The 100 s MPC climb at κ = 3 (fig11's h_ref) as a FlightSpec, its QPs in `form`.
FlightSpec ClimbSpec(QpKktForm form = QpKktForm::kAugmented) {
  FlightSpec spec;
  spec.aircraft = std::make_shared<const Aircraft>(TheFlight().ac);
  spec.icing.kappa = 3.0;
  spec.loop.h_ref_m = 1800.0;
  spec.loop.simulation.t_end_s = 100.0;
  LtvMpcSpec mpc;
  mpc.options.qp.kkt_form = form;
  spec.controller = mpc;
  return spec;
}

const StepData& Steps() {
  static const StepData d = [] {
    StepData s;
    const bench::Flight& f = TheFlight();
    Linearize(f.ac, f.icing.AtFraction(1.0), f.trim.x, f.trim.u, &s.iced);
    const FlightResult r = Fly(ClimbSpec());
    ArsLqrController servo(ArsLqrOptions{}, f.clean.A, f.clean.B);
    for (std::size_t k = 0; k + 1 < r.loop.samples.size(); ++k) {
      const ClosedLoopSample& c = r.loop.samples[k];
      const ClosedLoopSample& n = r.loop.samples[k + 1];
      ServoSignals sig;
      sig.x = StateVector(c.base.h, c.base.w, c.base.q, c.base.theta, c.base.u);
      const StateVector next(n.base.h, n.base.w, n.base.q, n.base.theta, n.base.u);
      sig.xdot = (next - sig.x) / 0.1;  // a rate close to the flight's, for realistic states
      sig.h_ref = 1800.0;
      sig.u_ref = 57.25;
      s.z.push_back(servo.AugmentedState(0, sig));
      s.delta.push_back(ControlVector(c.delta_e_cmd, c.delta_t_cmd));
    }
    return s;
  }();
  return d;
}

// One MPC step at Np = 30: the QP for the next state of the trajectory, warm-started from the
// previous step's (the model of the iced linearization, Λ > 0).
void BM_LtvMpcStep(benchmark::State& state) {
  const bench::Flight& f = TheFlight();
  const StepData& d = Steps();
  LtvMpcOptions o;
  o.horizon_steps = static_cast<int>(state.range(0));
  o.qp.kkt_form = FormOf(state.range(1));
  LtvMpcController mpc(o, ArsLqrOptions{}, f.clean.A, f.clean.B,
                       ResolveMpcLimits(o, f.ac.limits), 0.1);
  mpc.Redesign(d.iced.A, d.iced.B);
  std::size_t k = 0;
  mpc.Move(d.z[k], d.delta[k]);
  double iterations = 0.0, failures = 0.0;
  for (auto _ : state) {
    k = (k + 1) % d.z.size();
    const MpcMove& m = mpc.Move(d.z[k], d.delta[k]);
    iterations += m.qp_iterations;
    failures += m.source == MpcMoveSource::kQp ? 0.0 : 1.0;
    benchmark::DoNotOptimize(m.mu);
  }
  state.counters["qp_iterations"] =
      benchmark::Counter(iterations, benchmark::Counter::kAvgIterations);
  state.counters["qp_failures"] = benchmark::Counter(failures, benchmark::Counter::kAvgIterations);
}
BENCHMARK(BM_LtvMpcStep)->ArgsProduct({{30, 10}, {0, 1, 2}})->Unit(benchmark::kMicrosecond);

// One redesign: servo model, Λ, Van Loan (18 × 18 exponential), DARE, the QP's matrices.
void BM_LtvMpcRedesign(benchmark::State& state) {
  const bench::Flight& f = TheFlight();
  const StepData& d = Steps();
  LtvMpcOptions o;
  LtvMpcController mpc(o, ArsLqrOptions{}, f.clean.A, f.clean.B,
                       ResolveMpcLimits(o, f.ac.limits), 0.1);
  bool iced = false;
  for (auto _ : state) {
    const Linearization& l = iced ? d.iced : f.clean;
    iced = !iced;
    benchmark::DoNotOptimize(mpc.Redesign(l.A, l.B));
  }
}
BENCHMARK(BM_LtvMpcRedesign)->Unit(benchmark::kMicrosecond);

// A whole 100 s MPC climb at κ = 3 through Fly() (1000 QPs, 334 redesigns, records on).
void BM_Fly100sClimbLtvMpc(benchmark::State& state) {
  const FlightSpec spec = ClimbSpec(FormOf(state.range(0)));
  for (auto _ : state) {
    const FlightResult r = Fly(spec);
    if (r.status != FlightStatus::kOk) state.SkipWithError(r.message.c_str());
    benchmark::DoNotOptimize(r.loop.summary.cost_J);
  }
}
BENCHMARK(BM_Fly100sClimbLtvMpc)->Arg(0)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace icestab

BENCHMARK_MAIN();
