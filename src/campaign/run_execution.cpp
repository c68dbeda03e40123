// SPDX-License-Identifier: GPL-3.0-or-later
#include "icestab/campaign/run_execution.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>

#include "icestab/campaign/scenario_run.hpp"
#include "icestab/sim/an_ndi_loop.hpp"

namespace icestab {

RunOutput ExecuteRun(const Campaign& c, const RunSpec& run) {
  const auto start = std::chrono::steady_clock::now();
  RunOutput out;
  RunRow& row = out.row;
  row.run_id = run.id;
  row.ic_index = run.ic_index;
  row.kappa = run.kappa;
  row.steps = run.steps;
  row.delta = run.delta;
  Scenario sc = ScenarioForRun(c, run);
  row.variant = sc.name;
  const Aircraft& ac = *sc.aircraft;
  const TrimResult trim = Trim(ac, ac.aero, sc.trim);
  if (trim.status != TrimStatus::kOk) {
    row.status = "trim_failed";
    row.message = trim.message;
  } else {
    const IcingModel icing(ac, sc.icing);
    FullState x0;
    x0.head<kNumStates>() = PerturbedState(trim.x, run.delta, c.initial_conditions.third_is_w);
    x0[kGroundDistance] = 0.0;
    const bool record_ts =
        c.record.timeseries_runs < 0 || run.id < c.record.timeseries_runs ||
        run.ic_index < c.record.timeseries_ics;
    row.controller = sc.controller;
    constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
    row.max_weight_norm = kNaN;
    row.max_coupled_abscissa = kNaN;
    if (sc.controller == "an_ndi") {
      ClosedLoopOptions o = sc.closed_loop;
      o.record_time_series = record_ts;
      o.record_frozen = false;
      o.alpha_trim_rad = trim.alpha_rad;
      const AnNdiResult r =
          SimulateAnNdi(ac, icing, x0, trim.u, sc.an_ndi, o, sc.an_ndi_substeps);
      const ClosedLoopSummary& m = r.loop.summary;
      row.status = std::string(ToString(m.status));
      row.message = m.message;
      row.cost_J = m.cost_J;
      row.cost_lqr = row.lambda_min = row.lambda_max = kNaN;
      row.max_cl_abscissa = row.min_certificate_margin = kNaN;
      row.max_abs_h_err_m = m.max_abs_h_err_m;
      row.max_abs_u_err_mps = m.max_abs_u_err_mps;
      row.settling_time_s = m.settling_time_s;
      row.saturated_steps = m.saturated_steps;
      row.metrics = m.metrics;
      row.max_weight_norm = m.max_weight_norm;
      if (record_ts) {
        out.timeseries_csv = ClosedLoopTimeSeriesCsv(r.loop.samples);
        out.diagnostics_csv = AnNdiCsv(r.diagnostics);
      }
    } else if (sc.controller == "ars_lqr") {
      Linearization clean;
      Linearize(ac, ac.aero, trim.x, trim.u, &clean);
      ArsLqrController controller(sc.ars_lqr, clean.A, clean.B);
      ClosedLoopOptions o = sc.closed_loop;
      o.record_time_series = record_ts;
      o.record_frozen = c.record.frozen != FrozenRecording::kNone;
      o.alpha_trim_rad = trim.alpha_rad;
      const ClosedLoopResult r = SimulateArsLqr(ac, icing, x0, trim.u, &controller, o);
      const ClosedLoopSummary& m = r.summary;
      row.status = std::string(ToString(m.status));
      row.message = m.message;
      row.cost_J = m.cost_J;
      row.cost_lqr = m.cost_lqr;
      row.lambda_min = m.lambda_min;
      row.lambda_max = m.lambda_max;
      row.max_cl_abscissa = m.max_cl_abscissa;
      row.min_certificate_margin = m.min_certificate_margin;
      row.max_abs_h_err_m = m.max_abs_h_err_m;
      row.max_abs_u_err_mps = m.max_abs_u_err_mps;
      row.settling_time_s = m.settling_time_s;
      row.saturated_steps = m.saturated_steps;
      row.n_redesigns = m.n_redesigns;
      row.metrics = m.metrics;
      row.max_coupled_abscissa = m.max_coupled_abscissa;
      EncodeFrozen(r.frozen, c.record.frozen, &out.frozen_blob);
      if (record_ts) out.timeseries_csv = ClosedLoopTimeSeriesCsv(r.samples);
    } else {
      const OpenLoopResult r = SimulateOpenLoop(ac, icing, x0, trim.u, sc.simulation);
      row.status = std::string(ToString(r.status));
      row.message = r.message;
      row.cost_lqr = row.lambda_min = row.lambda_max = kNaN;
      row.max_cl_abscissa = row.min_certificate_margin = kNaN;
      // Open loop: the metrics measure the drift from the trim.
      MetricsAccumulator metrics(trim.alpha_rad, trim.x[kH], trim.x[kU]);
      for (std::size_t k = 0; k < r.samples.size(); ++k) {
        const TimeSample& s = r.samples[k];
        const StateVector x(s.h, s.w, s.q, s.theta, s.u);
        const ControlVector u(s.delta_e, s.delta_t);
        if (k == 0) {
          metrics.Start(x, u);
        } else {
          metrics.Step(s.t - r.samples[k - 1].t, x, u);
        }
      }
      row.metrics = metrics.metrics();
      for (const TimeSample& s : r.samples) {
        row.max_abs_h_err_m = std::max(row.max_abs_h_err_m, std::abs(s.h - trim.x[kH]));
        row.max_abs_u_err_mps = std::max(row.max_abs_u_err_mps, std::abs(s.u - trim.x[kU]));
      }
      if (record_ts) out.timeseries_csv = TimeSeriesCsv(r.samples);
    }
  }
  out.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return out;
}

}  // namespace icestab
