// SPDX-License-Identifier: GPL-3.0-or-later
#include "icestab/campaign/scenario_run.hpp"

#include <cmath>
#include <numbers>

#include "icestab/common/text.hpp"

namespace icestab {

ScenarioOutcome RunScenario(const Scenario& scenario) {
  ScenarioOutcome out;
  const Aircraft& ac = *scenario.aircraft;
  out.trim = Trim(ac, ac.aero, scenario.trim);
  if (out.trim.status != TrimStatus::kOk) {
    out.status = "trim_failed";
    out.message = "trim " + std::string(ToString(out.trim.status)) + ": " + out.trim.message;
    return out;
  }
  const IcingModel icing(ac, scenario.icing);
  FullState x0;
  x0.head<kNumStates>() = out.trim.x;
  x0[kGroundDistance] = 0.0;
  if (scenario.controller == "ars_lqr") {
    Linearization clean;
    Linearize(ac, ac.aero, out.trim.x, out.trim.u, &clean);
    ArsLqrController controller(scenario.ars_lqr, clean.A, clean.B);
    ClosedLoopOptions o = scenario.closed_loop;
    o.alpha_trim_rad = out.trim.alpha_rad;
    out.closed = SimulateArsLqr(ac, icing, x0, out.trim.u, &controller, o);
    out.status = std::string(ToString(out.closed.summary.status));
    out.message = out.closed.summary.message;
    return out;
  }
  if (scenario.controller == "an_ndi") {
    ClosedLoopOptions o = scenario.closed_loop;
    o.alpha_trim_rad = out.trim.alpha_rad;
    AnNdiResult r = SimulateAnNdi(ac, icing, x0, out.trim.u, scenario.an_ndi, o,
                                  scenario.an_ndi_substeps);
    out.closed = std::move(r.loop);
    out.an_ndi = std::move(r.diagnostics);
    out.status = std::string(ToString(out.closed.summary.status));
    out.message = out.closed.summary.message;
    return out;
  }
  out.run = SimulateOpenLoop(ac, icing, x0, out.trim.u, scenario.simulation);
  out.status = std::string(ToString(out.run.status));
  out.message = out.run.message;
  return out;
}

std::string TimeSeriesCsv(const std::vector<TimeSample>& samples) {
  std::string csv = "t,h,w,q,theta,u,alpha,V,delta_e,delta_t,x,ice\n";
  csv.reserve(csv.size() + samples.size() * 200);
  for (const TimeSample& s : samples) {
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
      "t,h,w,q,theta,u,alpha,V,delta_e,delta_t,x,ice,mu_e,mu_t,Lambda,sat_e,sat_t,w_cmd,q_cmd\n";
  csv.reserve(csv.size() + samples.size() * 320);
  for (const ClosedLoopSample& c : samples) {
    const TimeSample& s = c.base;
    const double row[] = {s.t,       s.h,     s.w,       s.q,       s.theta,  s.u,
                          s.alpha,   s.V,     s.delta_e, s.delta_t, s.x,      s.ice,
                          c.mu_e,    c.mu_t,  c.lambda,  c.sat_e ? 1.0 : 0.0,
                          c.sat_t ? 1.0 : 0.0, c.w_cmd, c.q_cmd};
    for (std::size_t i = 0; i < std::size(row); ++i) {
      if (i > 0) csv += ',';
      AppendExact(row[i], &csv);
    }
    csv += '\n';
  }
  return csv;
}

namespace {

constexpr int kMaxCsvEig = 7;

void AppendEigenvalues(const LoopEigenvalues& e, std::string* out) {
  for (int i = 0; i < kMaxCsvEig; ++i) {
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

}  // namespace

std::string FrozenCsv(const Scenario& scenario, const std::vector<FrozenRecord>& frozen) {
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
  for (int i = 1; i <= 9; ++i) {
    csv += ",eig_coupled_re_" + std::to_string(i) + ",eig_coupled_im_" + std::to_string(i);
  }
  csv += '\n';
  for (const FrozenRecord& r : frozen) {
    const LoopDesign& d = r.design;
    AppendExact(r.t, &csv);
    csv += ',';
    csv += LoopName(scenario.ars_lqr.structure, r.loop);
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
    for (int i = 0; i < 9; ++i) {
      csv += ',';
      if (i < r.coupled_eigenvalues.size()) AppendExact(r.coupled_eigenvalues[i].real(), &csv);
      csv += ',';
      if (i < r.coupled_eigenvalues.size()) AppendExact(r.coupled_eigenvalues[i].imag(), &csv);
    }
    csv += '\n';
  }
  return csv;
}

std::string FrozenJsonLines(const Scenario& scenario, const std::vector<FrozenRecord>& frozen) {
  std::string out;
  for (const FrozenRecord& r : frozen) {
    const LoopDesign& d = r.design;
    out += "{\"scenario\": " + JsonQuote(scenario.name) + ", \"t\": " + JsonNumber(r.t) +
           ", \"loop\": " + JsonQuote(LoopName(scenario.ars_lqr.structure, r.loop)) +
           ", \"Abar\": " + JsonMatrix(d.Abar) + ", \"Bbar\": " + JsonMatrix(d.Bbar) +
           ", \"Q\": " + JsonMatrix(d.Q) + ", \"R\": " + JsonMatrix(d.R) +
           ", \"Lambda\": " + JsonNumber(d.lambda) + ", \"K\": " + JsonMatrix(d.K) +
           ", \"P\": " + JsonMatrix(d.P) + "}\n";
  }
  return out;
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
    csv += '\n';
  }
  return csv;
}

EndChanges ComputeEndChanges(const std::vector<TimeSample>& samples) {
  EndChanges c;
  if (samples.size() < 2) return c;
  const TimeSample& a = samples.front();
  const TimeSample& b = samples.back();
  c.delta_h_m = b.h - a.h;
  c.delta_v_mps = b.V - a.V;
  c.delta_alpha_deg = (b.alpha - a.alpha) * 180.0 / std::numbers::pi;
  return c;
}

void WriteScenarioOutputs(const std::filesystem::path& dir, const Scenario& scenario,
                          const ScenarioOutcome& outcome) {
  const std::filesystem::path folder = dir / scenario.name;
  const bool closed = scenario.controller != "open_loop";
  const bool lqr = scenario.controller == "ars_lqr";
  std::vector<TimeSample> base;
  if (closed) {
    WriteFileAtomic(folder / "timeseries.csv", ClosedLoopTimeSeriesCsv(outcome.closed.samples));
    if (lqr) {
      WriteFileAtomic(folder / "frozen.csv", FrozenCsv(scenario, outcome.closed.frozen));
    } else {
      WriteFileAtomic(folder / "an_ndi.csv", AnNdiCsv(outcome.an_ndi));
    }
    base.reserve(outcome.closed.samples.size());
    for (const ClosedLoopSample& s : outcome.closed.samples) base.push_back(s.base);
  } else {
    WriteFileAtomic(folder / "timeseries.csv", TimeSeriesCsv(outcome.run.samples));
  }
  const std::vector<TimeSample>& samples = closed ? base : outcome.run.samples;
  const EndChanges c = ComputeEndChanges(samples);
  const double t_end = samples.empty() ? 0.0 : samples.back().t;
  std::string json = "{\n";
  auto field = [&json](const char* key, const std::string& value, bool last = false) {
    json += "  ";
    json += JsonQuote(key);
    json += ": ";
    json += value;
    json += last ? "\n" : ",\n";
  };
  field("scenario", JsonQuote(scenario.name));
  field("controller", JsonQuote(scenario.controller));
  if (lqr) field("structure", JsonQuote(ToString(scenario.ars_lqr.structure)));
  field("status", JsonQuote(outcome.status));
  field("message", JsonQuote(outcome.message));
  field("aircraft", JsonQuote(scenario.aircraft_path.string()));
  field("icing_configuration", JsonQuote(ToString(scenario.icing.configuration)));
  field("icing_law", JsonQuote(ToString(scenario.icing.law)));
  field("kappa", JsonNumber(scenario.icing.kappa));
  field("trim_alpha_deg", JsonNumber(outcome.trim.alpha_rad * 180.0 / std::numbers::pi));
  field("trim_delta_e_rad", JsonNumber(outcome.trim.delta_e_rad));
  field("trim_delta_t", JsonNumber(outcome.trim.delta_t));
  field("trim_residual", JsonNumber(outcome.trim.residual));
  field("t_end_s", JsonNumber(t_end));
  field("delta_h_m", JsonNumber(c.delta_h_m));
  field("delta_V_mps", JsonNumber(c.delta_v_mps));
  if (closed) {
    const ClosedLoopSummary& m = outcome.closed.summary;
    if (lqr) {
      field("weights", JsonQuote(scenario.weights_preset));
      field("lambda_mode", JsonQuote(ToString(scenario.ars_lqr.lambda.mode)));
      field("control_update", JsonQuote(ToString(scenario.closed_loop.update)));
      field("steps", JsonNumber(scenario.closed_loop.steps));
    } else {
      field("an_ndi_preset", JsonQuote(scenario.an_ndi_preset));
      field("altitude_law", JsonQuote(ToString(scenario.an_ndi.altitude_law)));
      field("adapt", scenario.an_ndi.adapt ? "true" : "false");
      field("max_observer_error_u_mps", JsonNumber(m.max_observer_error[0]));
      field("max_observer_error_w_mps", JsonNumber(m.max_observer_error[1]));
      field("max_observer_error_q_rad_s", JsonNumber(m.max_observer_error[2]));
      field("max_weight_norm", JsonNumber(m.max_weight_norm));
    }
    field("h_ref_m", JsonNumber(scenario.closed_loop.h_ref_m));
    field("u_ref_mps", JsonNumber(scenario.closed_loop.u_ref_mps));
    field("cost_J", JsonNumber(m.cost_J));
    field("max_abs_h_err_m", JsonNumber(m.max_abs_h_err_m));
    field("max_abs_u_err_mps", JsonNumber(m.max_abs_u_err_mps));
    field("final_h_err_m", JsonNumber(m.final_h_err_m));
    field("final_u_err_mps", JsonNumber(m.final_u_err_mps));
    field("max_climb_rate_mps", JsonNumber(m.max_climb_rate_mps));
    if (lqr) {
      field("cost_lqr", JsonNumber(m.cost_lqr));
      field("max_cl_abscissa", JsonNumber(m.max_cl_abscissa));
      field("min_certificate_margin", JsonNumber(m.min_certificate_margin));
      field("max_coupled_abscissa", JsonNumber(m.max_coupled_abscissa));
      field("lambda_min", JsonNumber(m.lambda_min));
      field("lambda_max", JsonNumber(m.lambda_max));
      field("n_redesigns", JsonNumber(m.n_redesigns));
      field("max_riccati_rel_residual", JsonNumber(m.max_riccati_rel_residual));
    } else {
      field("frozen_time_designs",
            JsonQuote("none: AN-NDI has no frozen-time linear design, so no eigenvalues"));
    }
    field("saturated_steps", JsonNumber(m.saturated_steps));
    if (lqr) field("max_substeps_used", JsonNumber(m.max_substeps_used));
    field("settling_time_s", JsonNumber(m.settling_time_s));
    const ComparisonMetrics& k = m.metrics;
    field("iae_h_m_s", JsonNumber(k.iae_h));
    field("iae_u_m", JsonNumber(k.iae_u));
    field("effort_e_rad2_s", JsonNumber(k.effort_e));
    field("effort_t_1_s", JsonNumber(k.effort_t));
    field("q_sign_changes", JsonNumber(k.q_sign_changes));
    field("tv_delta_e_rad", JsonNumber(k.tv_e));
    field("tv_delta_t", JsonNumber(k.tv_t));
    field("max_alpha_dev_deg", JsonNumber(k.max_alpha_dev_deg));
  }
  field("delta_alpha_deg", JsonNumber(c.delta_alpha_deg), true);
  json += "}\n";
  WriteFileAtomic(folder / "summary.json", json);
}

}  // namespace icestab
