// SPDX-License-Identifier: GPL-3.0-or-later
#pragma once
/// @file One row of runs.csv (docs/results-format.md): the record of one run, its CSV text and
/// the reader that finds its columns by header name (extra columns are ignored, so later
/// versions may add some). Pure functions, thread-safe.

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "icestab/campaign/campaign.hpp"
#include "icestab/campaign/dispersions.hpp"
#include "icestab/common/csv.hpp"
#include "icestab/sim/metrics.hpp"

namespace icestab {

/// One row of runs.csv.
struct RunRow {
  std::int64_t run_id = 0;
  int ic_index = 0;
  std::string variant;
  double kappa = 0.0;
  int steps = 0;
  IcDelta delta{};
  std::string status;
  std::string message;
  double cost_J = 0.0;
  double cost_lqr = 0.0;
  double lambda_min = 0.0;
  double lambda_max = 0.0;
  double max_cl_abscissa = 0.0;
  double min_certificate_margin = 0.0;
  double max_abs_h_err_m = 0.0;
  double max_abs_u_err_mps = 0.0;
  double settling_time_s = 0.0;
  int saturated_steps = 0;
  int n_redesigns = 0;
  /// The controller ("open_loop", "ars_lqr", "an_ndi", "ltv_mpc"). cost_lqr and lambda_min/max
  /// are ARS-LQR's and LTV-MPC's (NaN for the others); max_cl_abscissa and
  /// min_certificate_margin ARS-LQR's only.
  std::string controller;
  ComparisonMetrics metrics;     ///< sim/metrics.hpp
  double max_weight_norm = 0.0;  ///< AN-NDI's max ‖Ŵ_i‖; NaN for the others
  /// ARS-LQR with simulation.coupled_spectrum: max coupled closed-loop abscissa; else NaN
  double max_coupled_abscissa = 0.0;
  /// ARS-LQR: the applied gains on the plant (docs/plant.md); NaN for the others
  double max_true_cl_abscissa = 0.0;
  double min_true_certificate_margin = 0.0;
  /// ARS-LQR with analysis.margins: the worst margins of the run (docs/margins.md); NaN else
  double min_pm_deg = 0.0;
  double min_delay_margin_s = 0.0;
  double min_disk_alpha = 0.0;
  double min_disk_gm_db = 0.0;
  double min_disk_pm_deg = 0.0;
  double max_gm_low_db = 0.0;
  /// LTV-MPC: QPs solved, failed (fallback moves), most and mean iterations, failed
  /// redesigns, the largest DARE residual (docs/controller.md); NaN for the others
  double mpc_qp_solves = 0.0;
  double mpc_qp_failures = 0.0;
  double mpc_max_iterations = 0.0;
  double mpc_mean_iterations = 0.0;
  double mpc_redesign_failures = 0.0;
  double mpc_max_dare_residual = 0.0;
  /// With analysis.optimal_bound (not the open loop): J* of the run's plant, the KKT residual
  /// and the status of its SQP (docs/controller.md, "Optimal-cost bound"); NaN, NaN, "" else
  double optimal_cost_J = 0.0;
  double optimal_kkt_residual = 0.0;
  std::string optimal_status;
  /// ARS-LQR with analysis.ltv: the time-varying closed loop (docs/ltv.md); NaN and "" else
  double ltv_growth_exponent = 0.0;
  double ltv_mean_trace = 0.0;
  double ltv_max_window_growth = 0.0;
  double ltv_max_window_t_s = 0.0;
  std::string ltv_certified;  ///< "true", "false", or "" when not computed
  double ltv_rate_bound = 0.0;
  double ltv_bound_constant = 0.0;
  /// The plant's drawn dispersion (the identity without [plant.dispersions])
  PlantDispersion dispersion;
};

/// The header of runs.csv (with its line end).
std::string RunsCsvHeader();
/// One row of runs.csv with its line end: numbers exact (FormatExact), `variant` and `message`
/// always quoted, the other cells bare.
std::string FormatRunRow(const RunRow& row);

/// The rows of a parsed runs.csv, each column found by its header name (extra columns
/// ignored). Throws std::runtime_error naming the file when a column is missing ("no column
/// 'NAME'") or a cell is not a number where one is required.
std::vector<RunRow> ReadRunRows(const CsvTable& table);

/// One record as FormatRunRow writes it (line end optional), read against RunsCsvHeader();
/// `source` names it in error messages. Throws std::runtime_error when malformed.
RunRow ParseRunRow(std::string_view record, const std::string& source);

}  // namespace icestab
