// SPDX-License-Identifier: GPL-3.0-or-later
#include "icestab/campaign/run_execution.hpp"

#include <chrono>
#include <limits>

#include "icestab/campaign/scenario_outputs.hpp"

namespace icestab {
namespace {

// The summary's values in the row. The ARS-LQR-only columns stay NaN for the others, the
// AN-NDI-only and LTV-MPC-only ones for the others (docs/results-format.md, runs.csv).
void FillRow(const FlightSpec& flight, const FlightResult& r, RunRow* row) {
  constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
  const ClosedLoopSummary& m = r.loop.summary;
  const bool lqr = std::holds_alternative<ArsLqrSpec>(flight.controller);
  const bool ndi = std::holds_alternative<AnNdiSpec>(flight.controller);
  const bool mpc = std::holds_alternative<LtvMpcSpec>(flight.controller);
  row->controller = std::string(ControllerName(flight.controller));
  row->status = std::string(ToString(r.status));
  row->message = r.message;
  if (r.status == FlightStatus::kTrimFailed || r.status == FlightStatus::kBadInput) return;
  row->cost_J = m.cost_J;
  row->cost_lqr = lqr || mpc ? m.cost_lqr : kNaN;
  row->lambda_min = lqr || mpc ? m.lambda_min : kNaN;
  row->lambda_max = lqr || mpc ? m.lambda_max : kNaN;
  row->max_cl_abscissa = lqr ? m.max_cl_abscissa : kNaN;
  row->min_certificate_margin = lqr ? m.min_certificate_margin : kNaN;
  row->max_abs_h_err_m = m.max_abs_h_err_m;
  row->max_abs_u_err_mps = m.max_abs_u_err_mps;
  row->settling_time_s = m.settling_time_s;
  row->saturated_steps = m.saturated_steps;
  row->n_redesigns = m.n_redesigns;
  row->metrics = m.metrics;
  row->max_weight_norm = ndi ? m.max_weight_norm : kNaN;
  row->max_coupled_abscissa = lqr ? m.max_coupled_abscissa : kNaN;
  row->max_true_cl_abscissa = lqr ? m.max_true_cl_abscissa : kNaN;
  row->min_true_certificate_margin = lqr ? m.min_true_certificate_margin : kNaN;
  row->min_pm_deg = m.min_pm_deg;  // NaN unless analysis.margins (ARS-LQR or AN-NDI)
  row->min_delay_margin_s = m.min_delay_margin_s;
  row->min_disk_alpha = m.min_disk_alpha;
  row->min_disk_gm_db = m.min_disk_gm_db;
  row->min_disk_pm_deg = m.min_disk_pm_deg;
  row->max_gm_low_db = m.max_gm_low_db;
  row->mpc_qp_solves = mpc ? m.mpc_qp_solves : kNaN;
  row->mpc_qp_failures = mpc ? m.mpc_qp_failures : kNaN;
  row->mpc_max_iterations = mpc ? m.mpc_max_iterations : kNaN;
  row->mpc_mean_iterations = mpc ? m.mpc_mean_iterations : kNaN;
  row->mpc_redesign_failures = mpc ? m.mpc_redesign_failures : kNaN;
  row->mpc_max_dare_residual = mpc ? m.max_riccati_rel_residual : kNaN;
  const LtvSummary& v = m.ltv;  // computed for ARS-LQR with analysis.ltv
  row->ltv_growth_exponent = v.computed ? v.growth_exponent : kNaN;
  row->ltv_mean_trace = v.computed ? v.mean_trace : kNaN;
  row->ltv_max_window_growth = v.computed ? v.max_window_growth : kNaN;
  row->ltv_max_window_t_s = v.computed ? v.max_window_t_s : kNaN;
  row->ltv_certified = !v.computed ? "" : v.certified ? "true" : "false";
  row->ltv_rate_bound = v.computed ? v.rate_bound : kNaN;
  row->ltv_bound_constant = v.computed ? v.bound_constant : kNaN;
  row->optimal_cost_J = m.optimal_cost_J;  // NaN, NaN, "" unless analysis.optimal_bound
  row->optimal_kkt_residual = m.optimal_kkt_residual;
  row->optimal_status = m.optimal_status;
}

}  // namespace

RunOutput ExecuteRun(const Campaign& c, const RunSpec& run) {
  const auto start = std::chrono::steady_clock::now();
  RunOutput out;
  RunRow& row = out.row;
  row.run_id = run.id;
  row.ic_index = run.ic_index;
  row.kappa = run.kappa;
  row.steps = run.steps;
  row.delta = run.delta;
  FlightSpec flight = FlightForRun(c, run);
  row.variant = flight.name;
  row.dispersion = flight.plant.dispersion;
  const bool record_ts = c.record.timeseries_runs < 0 || run.id < c.record.timeseries_runs ||
                         run.ic_index < c.record.timeseries_ics;
  flight.loop.record_time_series = record_ts;
  flight.loop.record_frozen = c.record.frozen != FrozenRecording::kNone;
  const FlightResult r = Fly(flight);
  FillRow(flight, r, &row);
  EncodeFrozen(r.loop.frozen, c.record.frozen, &out.frozen_blob);
  // The window series with the analysis, as runs.csv's ltv_ columns (a run shorter than one
  // window has a series of none).
  if (!row.ltv_certified.empty()) EncodeLtvWindows(r.loop.ltv_windows, &out.ltv_windows_blob);
  if (record_ts && r.status != FlightStatus::kTrimFailed && r.status != FlightStatus::kBadInput) {
    if (std::holds_alternative<OpenLoopSpec>(flight.controller)) {
      out.timeseries_csv = TimeSeriesCsv(r.loop.samples);
    } else {
      out.timeseries_csv = ClosedLoopTimeSeriesCsv(r.loop.samples);
    }
    if (std::holds_alternative<AnNdiSpec>(flight.controller)) {
      out.diagnostics_csv = AnNdiCsv(r.an_ndi);
    }
  }
  out.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return out;
}

}  // namespace icestab
