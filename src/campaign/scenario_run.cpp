// SPDX-License-Identifier: GPL-3.0-or-later
#include "icestab/campaign/scenario_run.hpp"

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
  WriteFileAtomic(folder / "timeseries.csv", TimeSeriesCsv(outcome.run.samples));
  const EndChanges c = ComputeEndChanges(outcome.run.samples);
  const double t_end = outcome.run.samples.empty() ? 0.0 : outcome.run.samples.back().t;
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
  field("delta_alpha_deg", JsonNumber(c.delta_alpha_deg), true);
  json += "}\n";
  WriteFileAtomic(folder / "summary.json", json);
}

}  // namespace icestab
