// SPDX-License-Identifier: GPL-3.0-or-later
#include "icestab/campaign/scenario_outputs.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "icestab/campaign/dispersions.hpp"
#include "icestab/common/text.hpp"

namespace icestab {

std::string TimeSeriesCsv(const std::vector<ClosedLoopSample>& samples) {
  std::string csv = "t,h,w,q,theta,u,alpha,V,delta_e,delta_t,x,ice\n";
  csv.reserve(csv.size() + samples.size() * 200);
  for (const ClosedLoopSample& c : samples) {
    const TimeSample& s = c.base;
    const double row[] = {s.t, s.h, s.w, s.q, s.theta, s.u, s.alpha,
                          s.V, s.delta_e, s.delta_t, s.x, s.ice};
    for (std::size_t i = 0; i < std::size(row); ++i) {
      if (i > 0) csv += ',';
      AppendExact(row[i], &csv);
    }
    csv += '\n';
  }
  return csv;
}

std::string ClosedLoopTimeSeriesCsv(const std::vector<ClosedLoopSample>& samples) {
  std::string csv =
      "t,h,w,q,theta,u,alpha,V,delta_e,delta_t,x,ice,mu_e,mu_t,Lambda,sat_e,sat_t,w_cmd,q_cmd,"
      "delta_e_cmd,delta_t_cmd,u_gust,w_gust,ice_believed\n";
  csv.reserve(csv.size() + samples.size() * 320);
  for (const ClosedLoopSample& c : samples) {
    const TimeSample& s = c.base;
    const double row[] = {s.t,       s.h,     s.w,       s.q,       s.theta,  s.u,
                          s.alpha,   s.V,     s.delta_e, s.delta_t, s.x,      s.ice,
                          c.mu_e,    c.mu_t,  c.lambda,  c.sat_e ? 1.0 : 0.0,
                          c.sat_t ? 1.0 : 0.0, c.w_cmd, c.q_cmd, c.delta_e_cmd, c.delta_t_cmd,
                          c.u_gust, c.w_gust, c.ice_believed};
    for (std::size_t i = 0; i < std::size(row); ++i) {
      if (i > 0) csv += ',';
      AppendExact(row[i], &csv);
    }
    csv += '\n';
  }
  return csv;
}

namespace {

constexpr int kMaxCsvEig = kMaxLoopStates;
constexpr int kMaxCsvTrueEig = kMaxTrueLoopStates;
constexpr int kMaxCsvCoupledEig = 11;

// The servo structure of an ARS-LQR scenario (frozen-time records exist only for those).
ServoStructure StructureOf(const FlightSpec& scenario) {
  const auto* a = std::get_if<ArsLqrSpec>(&scenario.controller);
  return a != nullptr ? a->options.structure : ServoStructure::kFull;
}

template <typename Eig>
void AppendEigenvalues(const Eig& e, std::string* out, int columns = kMaxCsvEig) {
  for (int i = 0; i < columns; ++i) {
    *out += ',';
    if (i < e.size()) AppendExact(e[i].real(), out);
    *out += ',';
    if (i < e.size()) AppendExact(e[i].imag(), out);
  }
}

template <typename M>
std::string JsonMatrix(const M& m) {
  std::string s = "[";
  for (int i = 0; i < m.rows(); ++i) {
    s += i > 0 ? ",[" : "[";
    for (int j = 0; j < m.cols(); ++j) {
      if (j > 0) s += ',';
      s += JsonNumber(m(i, j));
    }
    s += ']';
  }
  return s + "]";
}

// `, "margins": {...}` with the recorded margins (±∞ as ±1e308, NaN as null), or nothing when
// they were not computed.
std::string MarginsJson(const LoopMargins& m) {
  if (m.status == MarginStatus::kNotRun) return {};
  std::string out = ", \"margins\": {\"status\": " + JsonQuote(ToString(m.status));
  VisitRecordedMargins(m, [&out](const char* name, double v) {
    if (std::isinf(v)) v = v > 0 ? 1e308 : -1e308;
    out += std::string(", \"") + name + "\": " + JsonNumber(v);
  });
  return out + "}";
}

}  // namespace

std::string FrozenCsv(const FlightSpec& scenario, const std::vector<FrozenRecord>& frozen) {
  const ServoStructure structure = StructureOf(scenario);
  std::string csv =
      "t,loop,Lambda,lambda_bar,mode_shift_1,mode_shift_2,mode_shift_3,mode_shift_4,"
      "cl_abscissa,certificate_margin,riccati_status,riccati_path,riccati_rel_residual,"
      "riccati_condition,riccati_steps,riccati_chord_steps";
  for (const char* group : {"eig_A", "eig_Abar", "eig_cl"}) {
    for (int i = 1; i <= kMaxCsvEig; ++i) {
      csv += std::string(",") + group + "_re_" + std::to_string(i) + "," + group + "_im_" +
             std::to_string(i);
    }
  }
  csv += ",coupled_abscissa";
  for (int i = 1; i <= kMaxCsvCoupledEig; ++i) {
    csv += ",eig_coupled_re_" + std::to_string(i) + ",eig_coupled_im_" + std::to_string(i);
  }
  // The true loop: the applied gain on the plant (docs/plant.md). true_computed = 0: the plant
  // was the design model at that time, the true values are the believed ones.
  csv += ",true_computed,true_cl_abscissa,true_certificate_margin";
  for (int i = 1; i <= kMaxCsvTrueEig; ++i) {
    csv += ",eig_true_re_" + std::to_string(i) + ",eig_true_im_" + std::to_string(i);
  }
  // The margins of the loop as flown (analysis.margins; empty when off), docs/margins.md.
  csv += ",margins_status";
  LoopMargins names;
  VisitRecordedMargins(names, [&csv](const char* name, double&) { csv += std::string(",") + name; });
  csv += '\n';
  for (const FrozenRecord& r : frozen) {
    const LoopDesign& d = r.design;
    AppendExact(r.t, &csv);
    csv += ',';
    csv += LoopName(structure, r.loop);
    csv += ',';
    AppendExact(d.lambda, &csv);
    csv += ',';
    AppendExact(d.lambda_bar, &csv);
    for (int j = 0; j < 4; ++j) {
      csv += ',';
      if (j < d.n_modes) AppendExact(d.mode_shift[j], &csv);
    }
    csv += ',';
    AppendExact(d.closed_abscissa, &csv);
    csv += ',';
    AppendExact(d.certificate_margin, &csv);
    csv += ',';
    csv += ToString(d.care_status);
    csv += ',';
    csv += ToString(d.care_path);
    csv += ',';
    AppendExact(d.care_residual, &csv);
    csv += ',';
    AppendExact(d.care_condition, &csv);
    csv += ',';
    csv += std::to_string(d.newton_iterations);
    csv += ',';
    csv += std::to_string(d.chord_iterations);
    AppendEigenvalues(d.eig_plant, &csv);
    AppendEigenvalues(d.eig_abar, &csv);
    AppendEigenvalues(d.eig_closed, &csv);
    csv += ',';
    if (!std::isnan(r.coupled_abscissa)) AppendExact(r.coupled_abscissa, &csv);
    AppendEigenvalues(r.coupled_eigenvalues, &csv, kMaxCsvCoupledEig);
    const TrueLoop& tl = r.true_loop;
    csv += tl.computed ? ",1," : ",0,";
    AppendExact(tl.abscissa, &csv);
    csv += ',';
    AppendExact(tl.certificate_margin, &csv);
    AppendEigenvalues(tl.eigenvalues, &csv, kMaxCsvTrueEig);
    const bool has_margins = r.margins.status != MarginStatus::kNotRun;
    csv += ',';
    if (has_margins) csv += ToString(r.margins.status);
    VisitRecordedMargins(r.margins, [&](const char*, double v) {
      csv += ',';
      if (has_margins) AppendExact(v, &csv);
    });
    csv += '\n';
  }
  return csv;
}

std::string FrozenJsonLines(const FlightSpec& scenario,
                            const std::vector<FrozenRecord>& frozen) {
  const ServoStructure structure = StructureOf(scenario);
  std::string out;
  for (const FrozenRecord& r : frozen) {
    const LoopDesign& d = r.design;
    out += "{\"scenario\": " + JsonQuote(scenario.name) + ", \"t\": " + JsonNumber(r.t) +
           ", \"loop\": " + JsonQuote(LoopName(structure, r.loop)) +
           ", \"Abar\": " + JsonMatrix(d.Abar) + ", \"Bbar\": " + JsonMatrix(d.Bbar) +
           ", \"Q\": " + JsonMatrix(d.Q) + ", \"R\": " + JsonMatrix(d.R) +
           ", \"Lambda\": " + JsonNumber(d.lambda) + ", \"K\": " + JsonMatrix(d.K) +
           ", \"P\": " + JsonMatrix(d.P) +
           ", \"Abar_plant\": " + JsonMatrix(r.true_loop.Abar_plant) +
           ", \"Bbar_plant\": " + JsonMatrix(r.true_loop.Bbar_plant) + MarginsJson(r.margins) +
           "}\n";
  }
  return out;
}

std::string LtvWindowsCsv(const ClosedLoopResult& loop) {
  std::string csv = "t_s,log_growth,growth\n";
  for (const LtvWindow& w : loop.ltv_windows) {
    AppendExact(w.t_s, &csv);
    csv += ',';
    AppendExact(w.log_growth, &csv);
    csv += ',';
    AppendExact(std::exp(w.log_growth), &csv);
    csv += '\n';
  }
  return csv;
}

std::string AnNdiCsv(const std::vector<AnNdiDiagnostic>& rows) {
  std::string csv = "t";
  for (const char* group : {"e_a", "d_hat", "d_true", "w_norm"}) {
    for (int i = 0; i < kNdiChannels; ++i) {
      csv += std::string(",") + group + "_" + std::string(ChannelName(i));
    }
  }
  csv += ",theta_cmd,q_cmd,climb_cmd,g_condition";
  for (int j = 1; j <= kRbfUnits; ++j) csv += ",phi_" + std::to_string(j);
  for (int i = 0; i < kNdiChannels; ++i) {
    for (int j = 1; j <= kRbfUnits; ++j) {
      csv += ",W_" + std::string(ChannelName(i)) + "_" + std::to_string(j);
    }
  }
  static const char* kInputs[kRbfInputs] = {"u", "w", "q", "theta", "de", "dt"};
  for (int j = 1; j <= kRbfUnits; ++j) {
    for (int k = 0; k < kRbfInputs; ++k) csv += ",c" + std::to_string(j) + "_" + kInputs[k];
  }
  // The sampled loop's margins (analysis.margins, docs/controller.md): the columns only when
  // the run computed them; empty on a row without them (the final row).
  const bool margins = std::any_of(rows.begin(), rows.end(), [](const AnNdiDiagnostic& d) {
    return d.margins.status != MarginStatus::kNotRun;
  });
  if (margins) {
    csv += ",margins_status";
    VisitRecordedMargins(rows.front().margins,
                         [&csv](const char* name, double) { csv += std::string(",") + name; });
  }
  csv += '\n';
  for (const AnNdiDiagnostic& d : rows) {
    AppendExact(d.t, &csv);
    auto put = [&csv](double v) {
      csv += ',';
      AppendExact(v, &csv);
    };
    for (const ChannelVector* v : {&d.e_a, &d.d_hat, &d.d_true, &d.weight_norm}) {
      for (int i = 0; i < kNdiChannels; ++i) put((*v)[i]);
    }
    put(d.theta_cmd);
    put(d.q_cmd);
    put(d.climb_cmd);
    put(d.g_condition);
    for (int j = 0; j < kRbfUnits; ++j) put(d.phi[j]);
    for (int i = 0; i < kNdiChannels; ++i) {
      for (int j = 0; j < kRbfUnits; ++j) put(d.weights(j, i));
    }
    for (int j = 0; j < kRbfUnits; ++j) {
      for (int k = 0; k < kRbfInputs; ++k) put(d.centres(k, j));
    }
    if (margins) {
      const bool has = d.margins.status != MarginStatus::kNotRun;
      csv += ',';
      if (has) csv += ToString(d.margins.status);
      VisitRecordedMargins(d.margins, [&](const char*, double v) {
        csv += ',';
        if (has) AppendExact(v, &csv);
      });
    }
    csv += '\n';
  }
  return csv;
}

EndChanges ComputeEndChanges(const std::vector<ClosedLoopSample>& samples) {
  EndChanges c;
  if (samples.size() < 2) return c;
  const TimeSample& a = samples.front().base;
  const TimeSample& b = samples.back().base;
  c.delta_h_m = b.h - a.h;
  c.delta_v_mps = b.V - a.V;
  c.delta_alpha_deg = (b.alpha - a.alpha) * 180.0 / std::numbers::pi;
  return c;
}

namespace {

// summary.json, written field by field in a fixed order (docs/results-format.md).
class SummaryJson {
 public:
  void Field(const char* key, const std::string& value) {
    json_ += first_ ? "{\n  " : ",\n  ";
    first_ = false;
    json_ += JsonQuote(key);
    json_ += ": ";
    json_ += value;
  }
  void Number(const char* key, double v) { Field(key, JsonNumber(v)); }
  void Text(const char* key, std::string_view v) { Field(key, JsonQuote(v)); }
  std::string Close() { return json_ + "\n}\n"; }

 private:
  std::string json_;
  bool first_ = true;
};

// The worst margins over the run (analysis.margins; docs/margins.md): ARS-LQR's over its
// frozen-time designs, AN-NDI's over its samples' discrete-time loops.
void RunMarginFields(const ClosedLoopSummary& m, SummaryJson* j) {
  j->Number("min_pm_deg", m.min_pm_deg);
  j->Number("min_delay_margin_s", m.min_delay_margin_s);
  j->Number("min_disk_alpha", m.min_disk_alpha);
  j->Number("min_disk_gm_db", m.min_disk_gm_db);
  j->Number("min_disk_pm_deg", m.min_disk_pm_deg);
  j->Number("max_gm_low_db", m.max_gm_low_db);
  j->Number("margin_failures", m.margin_failures);
}

// The weights preset and the design model (ARS-LQR's and LTV-MPC's, the same keys).
void WeightsAndDesignModel(const std::string& weights, const DesignModelSpec& dm, SummaryJson* j) {
  j->Text("weights", weights);
  j->Text("design_ice", ToString(dm.ice));
  j->Number("design_kappa_factor", dm.kappa_factor);
  j->Number("design_delay_s", dm.delay_s);
  j->Text("design_aero", ToString(dm.aero));
}

// The controller's own settings and records.
void ControllerFields(const FlightSpec& scenario, const ClosedLoopSummary& m, SummaryJson* j) {
  if (const auto* a = std::get_if<ArsLqrSpec>(&scenario.controller)) {
    WeightsAndDesignModel(a->weights_preset, a->design_model, j);
    j->Text("lambda_mode", ToString(a->options.lambda.mode));
    j->Text("control_update", ToString(scenario.loop.update));
    j->Number("steps", scenario.loop.steps);
  } else if (const auto* mp = std::get_if<LtvMpcSpec>(&scenario.controller)) {
    WeightsAndDesignModel(mp->weights_preset, mp->design_model, j);
    j->Text("lambda_mode", ToString(mp->design.lambda.mode));
    j->Number("steps", scenario.loop.steps);
    const LtvMpcOptions& o = mp->options;
    j->Number("horizon_steps", o.horizon_steps);
    j->Number("sample_s", o.sample_s > 0.0 ? o.sample_s : scenario.loop.simulation.dt_s);
    j->Number("elevator_rate_limit_deg_s", o.elevator_rate_limit_rad_s * 180.0 / std::numbers::pi);
    j->Number("throttle_rate_limit_per_s", o.throttle_rate_limit_per_s);
    j->Number("mpc_qp_solves", m.mpc_qp_solves);
    j->Number("mpc_qp_failures", m.mpc_qp_failures);
    j->Number("mpc_max_iterations", m.mpc_max_iterations);
    j->Number("mpc_mean_iterations", m.mpc_mean_iterations);
    j->Number("mpc_redesign_failures", m.mpc_redesign_failures);
    j->Number("mpc_max_dare_residual", m.max_riccati_rel_residual);
    j->Number("cost_lqr", m.cost_lqr);
    j->Number("lambda_min", m.lambda_min);
    j->Number("lambda_max", m.lambda_max);
    j->Number("n_redesigns", m.n_redesigns);
  } else if (const auto* n = std::get_if<AnNdiSpec>(&scenario.controller)) {
    j->Text("an_ndi_preset", n->preset);
    j->Text("design_aero", ToString(n->nominal_aero));
    j->Text("altitude_law", ToString(n->options.altitude_law));
    j->Field("adapt", n->options.adapt ? "true" : "false");
    j->Number("max_observer_error_u_mps", m.max_observer_error[0]);
    j->Number("max_observer_error_w_mps", m.max_observer_error[1]);
    j->Number("max_observer_error_q_rad_s", m.max_observer_error[2]);
    j->Number("max_weight_norm", m.max_weight_norm);
  }
}

// What every closed loop records: tracking, costs, the frozen-time verdict (ARS-LQR) and the
// comparison metrics.
void ClosedLoopFields(const FlightSpec& scenario, const ClosedLoopSummary& m, SummaryJson* j) {
  const bool lqr = std::holds_alternative<ArsLqrSpec>(scenario.controller);
  ControllerFields(scenario, m, j);
  j->Number("h_ref_m", scenario.loop.h_ref_m);
  j->Number("u_ref_mps", scenario.loop.u_ref_mps);
  j->Number("cost_J", m.cost_J);
  j->Number("max_abs_h_err_m", m.max_abs_h_err_m);
  j->Number("max_abs_u_err_mps", m.max_abs_u_err_mps);
  j->Number("final_h_err_m", m.final_h_err_m);
  j->Number("final_u_err_mps", m.final_u_err_mps);
  j->Number("max_climb_rate_mps", m.max_climb_rate_mps);
  if (lqr) {
    j->Number("cost_lqr", m.cost_lqr);
    j->Number("max_cl_abscissa", m.max_cl_abscissa);
    j->Number("min_certificate_margin", m.min_certificate_margin);
    j->Number("max_coupled_abscissa", m.max_coupled_abscissa);
    j->Number("max_true_cl_abscissa", m.max_true_cl_abscissa);
    j->Number("min_true_certificate_margin", m.min_true_certificate_margin);
    j->Field("margins", scenario.loop.margins ? "true" : "false");
    if (scenario.loop.margins) {
      RunMarginFields(m, j);
    }
    // The time-varying closed loop along the run (analysis.ltv, docs/ltv.md).
    j->Field("ltv", scenario.loop.ltv ? "true" : "false");
    if (scenario.loop.ltv && m.ltv.computed) {
      const LtvSummary& v = m.ltv;
      j->Number("ltv_states", v.n_states);
      j->Number("ltv_growth_exponent", v.growth_exponent);
      j->Number("ltv_mean_trace", v.mean_trace);
      j->Number("ltv_log_det_per_s", v.log_det / v.t_end_s);
      j->Number("ltv_max_window_growth", v.max_window_growth);
      j->Number("ltv_max_window_t_s", v.max_window_t_s);
      j->Field("ltv_certified", v.certified ? "true" : "false");
      j->Number("ltv_rate_bound", v.rate_bound);
      j->Number("ltv_bound_constant", v.bound_constant);
      j->Number("ltv_metric_constant", v.metric_constant);
      j->Number("ltv_window_s", scenario.loop.ltv_options.window_s);
      j->Number("ltv_window_stride_s", scenario.loop.ltv_options.window_stride_s);
    }
    j->Number("lambda_min", m.lambda_min);
    j->Number("lambda_max", m.lambda_max);
    j->Number("n_redesigns", m.n_redesigns);
    j->Number("max_riccati_rel_residual", m.max_riccati_rel_residual);
  } else if (std::holds_alternative<LtvMpcSpec>(scenario.controller)) {
    j->Text("frozen_time_designs", "none: the LTV-MPC's designs are its QPs (mpc_ keys)");
  } else {
    j->Text("frozen_time_designs",
            "none: AN-NDI has no frozen-time linear design, so no eigenvalues");
    // The sampled loop's worst margins over the samples (docs/controller.md); nothing when off.
    if (scenario.loop.margins) {
      j->Field("margins", "true");
      RunMarginFields(m, j);
    }
  }
  j->Number("saturated_steps", m.saturated_steps);
  if (lqr) j->Number("max_substeps_used", m.max_substeps_used);
  j->Number("settling_time_s", m.settling_time_s);
  const ComparisonMetrics& k = m.metrics;
  j->Number("iae_h_m_s", k.iae_h);
  j->Number("iae_u_m", k.iae_u);
  j->Number("effort_e_rad2_s", k.effort_e);
  j->Number("effort_t_1_s", k.effort_t);
  j->Number("q_sign_changes", k.q_sign_changes);
  j->Number("tv_delta_e_rad", k.tv_e);
  j->Number("tv_delta_t", k.tv_t);
  j->Number("max_alpha_dev_deg", k.max_alpha_dev_deg);
  // The optimal-cost bound of the run (analysis.optimal_bound, docs/controller.md).
  if (scenario.loop.optimal_bound) {
    j->Number("optimal_cost_J", m.optimal_cost_J);
    j->Number("optimal_kkt_residual", m.optimal_kkt_residual);
    j->Text("optimal_status", m.optimal_status);
  }
}

std::string SummaryText(const FlightSpec& scenario, const FlightResult& result) {
  const bool closed = !std::holds_alternative<OpenLoopSpec>(scenario.controller);
  const auto& samples = result.loop.samples;
  const EndChanges c = ComputeEndChanges(samples);
  SummaryJson j;
  j.Text("scenario", scenario.name);
  j.Text("controller", ControllerName(scenario.controller));
  if (const auto* a = std::get_if<ArsLqrSpec>(&scenario.controller)) {
    j.Text("structure", ToString(a->options.structure));
  }
  j.Text("status", ToString(result.status));
  j.Text("message", result.message);
  j.Text("aircraft", scenario.aircraft_path.string());
  j.Text("icing_configuration", ToString(scenario.icing.configuration));
  j.Text("icing_law", ToString(scenario.icing.law));
  j.Number("kappa", scenario.icing.kappa);
  j.Number("trim_alpha_deg", result.trim.alpha_rad * 180.0 / std::numbers::pi);
  j.Number("trim_delta_e_rad", result.trim.delta_e_rad);
  j.Number("trim_delta_t", result.trim.delta_t);
  j.Number("trim_residual", result.trim.residual);
  j.Number("t_end_s", samples.empty() ? 0.0 : samples.back().base.t);
  j.Number("delta_h_m", c.delta_h_m);
  j.Number("delta_V_mps", c.delta_v_mps);
  if (closed) ClosedLoopFields(scenario, result.loop.summary, &j);
  j.Number("delta_alpha_deg", c.delta_alpha_deg);
  VisitDrawnValues(scenario.plant.dispersion,
                   [&j](const char* name, double v) { j.Number(name, v); });
  return j.Close();
}

}  // namespace

void WriteScenarioOutputs(const std::filesystem::path& dir, const FlightSpec& scenario,
                          const FlightResult& result) {
  const std::filesystem::path folder = dir / scenario.name;
  const auto& samples = result.loop.samples;
  if (std::holds_alternative<OpenLoopSpec>(scenario.controller)) {
    WriteFileAtomic(folder / "timeseries.csv", TimeSeriesCsv(samples));
  } else {
    WriteFileAtomic(folder / "timeseries.csv", ClosedLoopTimeSeriesCsv(samples));
  }
  if (std::holds_alternative<ArsLqrSpec>(scenario.controller)) {
    WriteFileAtomic(folder / "frozen.csv", FrozenCsv(scenario, result.loop.frozen));
    if (scenario.loop.ltv) WriteFileAtomic(folder / "ltv_windows.csv", LtvWindowsCsv(result.loop));
  } else if (std::holds_alternative<AnNdiSpec>(scenario.controller)) {
    WriteFileAtomic(folder / "an_ndi.csv", AnNdiCsv(result.an_ndi));
  }
  WriteFileAtomic(folder / "summary.json", SummaryText(scenario, result));
}

}  // namespace icestab
