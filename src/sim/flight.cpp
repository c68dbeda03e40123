// SPDX-License-Identifier: GPL-3.0-or-later
#include "icestab/sim/flight.hpp"

#include <algorithm>
#include <cmath>

#include "icestab/sim/metrics.hpp"
#include "icestab/sim/optimal_bound.hpp"
#include "icestab/model/plant.hpp"

namespace icestab {
namespace {

template <typename... F>
struct Overloaded : F... {
  using F::operator()...;
};
// C++20 deduces this from an aggregate's initializers; clang 14 (the fuzz and TSan builds) does
// not implement that yet and needs the guide.
template <typename... F>
Overloaded(F...) -> Overloaded<F...>;

// The open loop's summary: the drift from the trim it started from.
void SummarizeOpenLoop(const OpenLoopResult& r, const TrimResult& trim, FlightResult* out) {
  ClosedLoopSummary& sum = out->loop.summary;
  sum.status = r.status;
  sum.message = r.message;
  MetricsAccumulator metrics(trim.alpha_rad, trim.x[kH], trim.x[kU]);
  out->loop.samples.reserve(r.samples.size());
  for (std::size_t k = 0; k < r.samples.size(); ++k) {
    const TimeSample& s = r.samples[k];
    const StateVector x(s.h, s.w, s.q, s.theta, s.u);
    const ControlVector u(s.delta_e, s.delta_t);
    if (k == 0) {
      metrics.Start(x, u);
    } else {
      metrics.Step(s.t - r.samples[k - 1].t, x, u);
    }
    sum.max_abs_h_err_m = std::max(sum.max_abs_h_err_m, std::abs(s.h - trim.x[kH]));
    sum.max_abs_u_err_mps = std::max(sum.max_abs_u_err_mps, std::abs(s.u - trim.x[kU]));
    ClosedLoopSample c;
    c.base = s;
    out->loop.samples.push_back(c);
  }
  sum.metrics = metrics.metrics();
  sum.t_end_s = r.samples.empty() ? 0.0 : r.samples.back().t;
}

}  // namespace

std::string_view ControllerName(const ControllerSpec& c) {
  return std::visit(Overloaded{[](const OpenLoopSpec&) { return std::string_view("open_loop"); },
                               [](const ArsLqrSpec&) { return std::string_view("ars_lqr"); },
                               [](const AnNdiSpec&) { return std::string_view("an_ndi"); },
                               [](const LtvMpcSpec&) { return std::string_view("ltv_mpc"); }},
                    c);
}

StateVector PerturbedState(const StateVector& trim, const IcDelta& d, bool third_is_w) {
  StateVector x = trim;
  const double alpha = std::atan2(trim[kW], trim[kU]);
  x[kH] += d[0];
  x[kU] += d[1];
  if (third_is_w) {
    x[kW] += d[2];
  } else {
    x[kW] = x[kU] * std::tan(alpha + d[2]);
  }
  x[kQ] += d[3];
  x[kTheta] += d[4];
  return x;
}

std::string FlightSpec::Validate() const {
  if (aircraft == nullptr) return "no aircraft";
  if (std::string p = trim.Validate(); !p.empty()) return "trim: " + p;
  if (std::string p = icing.Validate(); !p.empty()) return "icing: " + p;
  if (std::string p = loop.Validate(); !p.empty()) return "loop: " + p;
  if (initial) {
    for (double d : initial->delta) {
      if (!std::isfinite(d)) return "initial offset: values must be finite";
    }
  }
  if (std::string p = plant.Validate(); !p.empty()) return "plant: " + p;
  return std::visit(
      Overloaded{[this](const OpenLoopSpec&) {
                   // Controls held at the trim: no actuator, sensor or (wired) gust applies.
                   if (plant.actuators.any() || plant.sensors.any() || plant.turbulence.enabled) {
                     return std::string(
                         "open_loop: plant actuators, sensors and turbulence need a closed loop "
                         "(the open loop flies dispersions only)");
                   }
                   return std::string();
                 },
                 [this](const ArsLqrSpec& a) {
                   std::string p = a.options.Validate();
                   if (p.empty()) p = a.design_model.Validate();
                   if (p.empty() && a.design_model.actuators && !plant.actuators.any()) {
                     p = "design_model.actuators = true needs plant actuators to model";
                   }
                   return p.empty() ? p : "ars_lqr: " + p;
                 },
                 [](const AnNdiSpec& a) {
                   std::string p = a.options.Validate();
                   if (p.empty() && a.substeps < 1) p = "substeps must be >= 1";
                   return p.empty() ? p : "an_ndi: " + p;
                 },
                 [this](const LtvMpcSpec& m) {
                   std::string p = m.design.Validate();
                   if (p.empty()) p = m.options.Validate();
                   if (p.empty()) p = m.design_model.Validate();
                   if (p.empty() && m.design.structure != ServoStructure::kFull) {
                     p = "the servo structure must be full";
                   }
                   if (p.empty() && m.design_model.actuators && !plant.actuators.any()) {
                     p = "design_model.actuators = true needs plant actuators to model";
                   }
                   if (p.empty() && m.options.sample_s > 0.0) {
                     p = MpcSamplePeriodProblem(m.options.sample_s, loop.simulation.dt_s);
                   }
                   return p.empty() ? p : "ltv_mpc: " + p;
                 }},
      controller);
}

namespace {

// J* of the run in *loop (docs/controller.md, "Optimal-cost bound") into its summary.
void ComputeOptimalBound(const PlantInstance& plant, const StateVector& x0,
                         const ControlVector& u_trim, const ClosedLoopOptions& o, int substeps,
                         ClosedLoopResult* loop) {
  ClosedLoopSummary& sum = loop->summary;
  if (loop->charged_controls.empty()) {
    sum.optimal_status = "no_steps";
    return;
  }
  const SqpResult r = SolveRunBound(plant, x0, u_trim, o, substeps, loop->charged_controls);
  sum.optimal_status = std::string(ToString(r.status));
  sum.optimal_kkt_residual = r.kkt_residual;
  if (r.status != SqpStatus::kBadInput) sum.optimal_cost_J = r.cost;
}

}  // namespace

FlightResult Fly(const FlightSpec& spec) {
  FlightResult out;
  // A flight ended before it started: the result and its summary say the same.
  auto end_early = [&out](FlightStatus status, std::string message) {
    out.loop.summary.status = out.status = status;
    out.loop.summary.message = out.message = std::move(message);
    return out;
  };
  if (std::string problem = spec.Validate(); !problem.empty()) {
    return end_early(FlightStatus::kBadInput, std::move(problem));
  }
  // The plant: the nominal aircraft with its dispersions (the same object when there are none).
  const Aircraft& nominal = *spec.aircraft;
  std::optional<Aircraft> dispersed;
  if (!spec.plant.dispersion.identity()) {
    dispersed.emplace(DispersedAircraft(nominal, spec.plant.dispersion));
  }
  const Aircraft& ac = dispersed ? *dispersed : nominal;
  out.trim = Trim(ac, ac.aero, spec.trim);
  if (out.trim.status != TrimStatus::kOk) {
    return end_early(FlightStatus::kTrimFailed,
                     "trim " + std::string(ToString(out.trim.status)) + ": " + out.trim.message);
  }
  const IcingSchedule schedule = DispersedSchedule(spec.icing, spec.plant.dispersion);
  if (std::string p = schedule.Validate(); !p.empty()) {
    return end_early(FlightStatus::kBadInput, "plant: dispersed icing: " + p);
  }
  const IcingModel icing(ac, schedule);
  const PlantInstance plant = MakePlant(ac, icing, out.trim.x, spec.plant);
  FullState x0;
  x0.head<kNumStates>() =
      spec.initial ? PerturbedState(out.trim.x, spec.initial->delta, spec.initial->third_is_w)
                   : out.trim.x;
  x0[kGroundDistance] = 0.0;
  ClosedLoopOptions o = spec.loop;
  o.alpha_trim_rad = out.trim.alpha_rad;
  // The design model of ARS-LQR and LTV-MPC: its aircraft, its clean trim's linearization
  // (Eq. 53's reference A_0) and the design options with the plant's actuator lags when the
  // design models them. Null (the flight ended, trim failed) when the design model has no trim.
  Linearization clean;
  auto design_model = [&](const DesignModelSpec& dm, ArsLqrOptions* options) -> const Aircraft* {
    const Aircraft& believed = dm.aero == DesignAero::kPlant ? ac : nominal;
    TrimResult believed_trim = out.trim;
    if (&believed != &ac) believed_trim = Trim(believed, believed.aero, spec.trim);
    if (believed_trim.status != TrimStatus::kOk) {
      end_early(FlightStatus::kTrimFailed, "design model trim " +
                                               std::string(ToString(believed_trim.status)) +
                                               ": " + believed_trim.message);
      return nullptr;
    }
    Linearize(believed, believed.aero, believed_trim.x, believed_trim.u, &clean);
    if (dm.actuators) {
      options->actuator_tau_s = {spec.plant.actuators.elevator.tau_s,
                                 spec.plant.actuators.throttle.tau_s};
      options->actuator_rate_weight = dm.actuator_rate_weight;
    }
    return &believed;
  };
  std::visit(
      Overloaded{
          [&](const OpenLoopSpec&) {
            const OpenLoopResult r = SimulateOpenLoop(ac, icing, x0, out.trim.u, o.simulation);
            SummarizeOpenLoop(r, out.trim, &out);
          },
          [&](const ArsLqrSpec& a) {
            ArsLqrOptions options = a.options;
            const Aircraft* believed = design_model(a.design_model, &options);
            if (believed == nullptr) return;
            ArsLqrController controller(options, clean.A, clean.B);
            const DesignModel design(*believed, schedule, a.design_model);
            out.loop = SimulateArsLqr(plant, design, x0, out.trim.u, &controller, o);
          },
          [&](const LtvMpcSpec& m) {
            ArsLqrOptions design = m.design;
            const Aircraft* believed_ptr = design_model(m.design_model, &design);
            if (believed_ptr == nullptr) return;
            const Aircraft& believed = *believed_ptr;
            const double T = m.options.sample_s > 0.0 ? m.options.sample_s : o.simulation.dt_s;
            const MpcLimits limits = ResolveMpcLimits(m.options, believed.limits);
            for (int j = 0; j < kNumControls; ++j) {
              if (!(limits.lo[j] < limits.hi[j])) {
                end_early(FlightStatus::kBadInput,
                          "ltv_mpc: a range limit with min >= max after the aircraft's limits "
                          "fill the unset ones");
                return;
              }
            }
            LtvMpcController controller(m.options, design, clean.A, clean.B, limits, T);
            const DesignModel model(believed, schedule, m.design_model);
            out.loop = SimulateLtvMpc(plant, model, x0, out.trim.u, &controller, o);
          },
          [&](const AnNdiSpec& a) {
            const Aircraft& believed = a.nominal_aero == DesignAero::kPlant ? ac : nominal;
            AnNdiResult r =
                SimulateAnNdi(believed, plant, x0, out.trim.u, a.options, o, a.substeps);
            out.loop = std::move(r.loop);
            out.an_ndi = std::move(r.diagnostics);
          }},
      spec.controller);
  if (o.optimal_bound && !std::holds_alternative<OpenLoopSpec>(spec.controller)) {
    // AN-NDI's held controls are integrated with its own sub-steps; the others' with one RK4
    // step per simulation step (docs/controller.md, "Optimal-cost bound").
    const AnNdiSpec* an_ndi = std::get_if<AnNdiSpec>(&spec.controller);
    ComputeOptimalBound(plant, x0.head<kNumStates>(), out.trim.u, o, an_ndi ? an_ndi->substeps : 1,
                        &out.loop);
  }
  out.status = out.loop.summary.status;
  out.message = out.loop.summary.message;
  return out;
}

}  // namespace icestab
