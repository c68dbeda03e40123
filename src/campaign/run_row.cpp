// SPDX-License-Identifier: GPL-3.0-or-later
#include "icestab/campaign/run_row.hpp"

#include <algorithm>
#include <array>
#include <limits>
#include <stdexcept>

#include "icestab/common/text.hpp"

namespace icestab {
namespace {

constexpr std::array<const char*, kNumIcDims> kDeltaColumns = {"dh_m", "du_mps", "dalpha_or_dw",
                                                               "dq_rad_s", "dtheta_rad"};

// The one list of runs.csv's columns, in file order: `visit(name, field)` for numbers and
// `visit(name, field, quoting)` for text. Row is RunRow (reading) or const RunRow (writing).
template <typename Row, typename Visit>
void VisitColumns(Row& r, Visit&& visit) {
  visit("run_id", r.run_id);
  visit("ic_index", r.ic_index);
  visit("variant", r.variant, CsvQuoting::kAlways);
  visit("kappa", r.kappa);
  visit("steps", r.steps);
  for (int k = 0; k < kNumIcDims; ++k) visit(kDeltaColumns[k], r.delta[k]);
  visit("status", r.status, CsvQuoting::kWhenNeeded);
  visit("message", r.message, CsvQuoting::kAlways);
  visit("cost_J", r.cost_J);
  visit("cost_lqr", r.cost_lqr);
  visit("lambda_min", r.lambda_min);
  visit("lambda_max", r.lambda_max);
  visit("max_cl_abscissa", r.max_cl_abscissa);
  visit("min_certificate_margin", r.min_certificate_margin);
  visit("max_abs_h_err_m", r.max_abs_h_err_m);
  visit("max_abs_u_err_mps", r.max_abs_u_err_mps);
  visit("settling_time_s", r.settling_time_s);
  visit("saturated_steps", r.saturated_steps);
  visit("n_redesigns", r.n_redesigns);
  visit("controller", r.controller, CsvQuoting::kWhenNeeded);
  auto& m = r.metrics;
  visit("iae_h", m.iae_h);
  visit("iae_u", m.iae_u);
  visit("effort_e", m.effort_e);
  visit("effort_t", m.effort_t);
  visit("q_sign_changes", m.q_sign_changes);
  visit("tv_delta_e", m.tv_e);
  visit("tv_delta_t", m.tv_t);
  visit("max_alpha_dev_deg", m.max_alpha_dev_deg);
  visit("max_weight_norm", r.max_weight_norm);
  visit("max_coupled_abscissa", r.max_coupled_abscissa);
  visit("max_true_cl_abscissa", r.max_true_cl_abscissa);
  visit("min_true_certificate_margin", r.min_true_certificate_margin);
  visit("min_pm_deg", r.min_pm_deg);
  visit("min_delay_margin_s", r.min_delay_margin_s);
  visit("min_disk_alpha", r.min_disk_alpha);
  visit("min_disk_gm_db", r.min_disk_gm_db);
  visit("min_disk_pm_deg", r.min_disk_pm_deg);
  visit("max_gm_low_db", r.max_gm_low_db);
  visit("ltv_growth_exponent", r.ltv_growth_exponent);
  visit("ltv_mean_trace", r.ltv_mean_trace);
  visit("ltv_max_window_growth", r.ltv_max_window_growth);
  visit("ltv_max_window_t_s", r.ltv_max_window_t_s);
  visit("ltv_certified", r.ltv_certified, CsvQuoting::kWhenNeeded);
  visit("ltv_rate_bound", r.ltv_rate_bound);
  visit("ltv_bound_constant", r.ltv_bound_constant);
  visit("mpc_qp_solves", r.mpc_qp_solves);
  visit("mpc_qp_failures", r.mpc_qp_failures);
  visit("mpc_max_iterations", r.mpc_max_iterations);
  visit("mpc_mean_iterations", r.mpc_mean_iterations);
  visit("mpc_redesign_failures", r.mpc_redesign_failures);
  visit("mpc_max_dare_residual", r.mpc_max_dare_residual);
  visit("optimal_cost_J", r.optimal_cost_J);
  visit("optimal_kkt_residual", r.optimal_kkt_residual);
  visit("optimal_status", r.optimal_status, CsvQuoting::kWhenNeeded);
  VisitDrawnValues(r.dispersion, [&visit](const char* name, auto& v) { visit(name, v); });
}

// Writes one row's cells.
struct CellWriter {
  std::string* out;
  bool first = true;
  void Separate() {
    if (!first) *out += ',';
    first = false;
  }
  void operator()(const char*, double v) {
    Separate();
    AppendExact(v, out);
  }
  void operator()(const char*, std::int64_t v) {
    Separate();
    *out += std::to_string(v);
  }
  void operator()(const char*, int v) { (*this)(nullptr, static_cast<std::int64_t>(v)); }
  void operator()(const char*, const std::string& s, CsvQuoting q) {
    Separate();
    AppendCsvCell(s, q, out);
  }
};

// Columns added after the first stores were written (issues 13, 14, 15 and 16): a store written
// before them lacks them and still reads — its plant was the design model (the true values are
// the believed ones, the dispersion the identity), it computed no margins, no time-varying
// analysis and no optimal-cost bound (NaN, "").
bool IsLaterColumn(std::string_view name) {
  return name.starts_with("true_") || name == "max_true_cl_abscissa" ||
         name == "min_true_certificate_margin" || name.starts_with("min_pm") ||
         name.starts_with("min_delay") || name.starts_with("min_disk") ||
         name == "max_gm_low_db" || name.starts_with("ltv_") || name.starts_with("mpc_") ||
         name.starts_with("optimal_");
}

constexpr std::size_t kAbsent = static_cast<std::size_t>(-1);

// Reads one record's cells into a row, the columns located once by name.
class CellReader {
 public:
  explicit CellReader(const CsvTable& t) : table_(t) {
    RunRow probe;
    VisitColumns(probe, [this](const char* name, auto&&...) {
      const auto& h = table_.header();
      const bool present = std::find(h.begin(), h.end(), name) != h.end();
      columns_.push_back(present || !IsLaterColumn(name) ? table_.Column(name) : kAbsent);
    });
    const auto& h = table_.header();
    old_store_ = std::find(h.begin(), h.end(), "max_true_cl_abscissa") == h.end();
  }
  RunRow Read(std::size_t record) {
    RunRow r;
    record_ = record;
    next_ = 0;
    VisitColumns(r, *this);
    if (old_store_) {
      r.max_true_cl_abscissa = r.max_cl_abscissa;
      r.min_true_certificate_margin = r.min_certificate_margin;
    }
    return r;
  }
  void operator()(const char* name, double& v) {
    const std::size_t c = columns_[next_++];
    if (c == kAbsent) {
      if (!std::string_view(name).starts_with("true_")) v = std::numeric_limits<double>::quiet_NaN();
      return;  // a drawn dispersion value keeps the identity
    }
    v = CsvNumber(table_, record_, c);
  }
  void operator()(const char*, std::int64_t& v) {
    v = CsvInteger(table_, record_, columns_[next_++]);
  }
  void operator()(const char* name, int& v) {
    std::int64_t wide = 0;
    (*this)(name, wide);
    if (wide < std::numeric_limits<int>::min() || wide > std::numeric_limits<int>::max()) {
      throw std::runtime_error(table_.source() + ": line " +
                               std::to_string(table_.LineOf(record_)) + ", column '" + name +
                               "': " + std::to_string(wide) + " is out of range");
    }
    v = static_cast<int>(wide);
  }
  void operator()(const char*, std::string& s, CsvQuoting) {
    const std::size_t c = columns_[next_++];
    s = c == kAbsent ? std::string() : table_.records()[record_][c];
  }

 private:
  const CsvTable& table_;
  std::vector<std::size_t> columns_;  // file column of each VisitColumns column (or kAbsent)
  std::size_t record_ = 0, next_ = 0;
  bool old_store_ = false;
};

}  // namespace

std::string RunsCsvHeader() {
  std::string header;
  const RunRow probe;
  VisitColumns(probe, [&header](const char* name, auto&&...) {
    header += (header.empty() ? "" : ",") + std::string(name);
  });
  return header + "\n";
}

std::string FormatRunRow(const RunRow& row) {
  std::string s;
  VisitColumns(row, CellWriter{&s});
  s += '\n';
  return s;
}

std::vector<RunRow> ReadRunRows(const CsvTable& table) {
  CellReader reader(table);
  std::vector<RunRow> rows;
  rows.reserve(table.records().size());
  for (std::size_t r = 0; r < table.records().size(); ++r) rows.push_back(reader.Read(r));
  return rows;
}

RunRow ParseRunRow(std::string_view record, const std::string& source) {
  const CsvTable table(RunsCsvHeader() + std::string(record), source);
  if (table.records().size() != 1) {
    throw std::runtime_error(source + ": not one runs.csv record");
  }
  return ReadRunRows(table).front();
}

}  // namespace icestab
