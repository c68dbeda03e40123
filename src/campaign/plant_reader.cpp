// SPDX-License-Identifier: GPL-3.0-or-later
#include "plant_reader.hpp"

#include <numbers>
#include <regex>
#include <set>

namespace icestab::detail {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

// One group's law: {distribution = "normal", sigma} or {distribution = "uniform", half_width}.
// `max_relative` bounds a relative law so that every factor 1 + δ stays > 0 (3σ, w < 1).
DispersionLaw ReadLaw(TomlSection s, const char* key, bool relative, const char* unit) {
  DispersionLaw law;
  s.Raw(key);  // known even when absent (suggestions for typos)
  if (!s.Has(key)) return law;
  TomlSection t = s.Table(key);  // here, or only in the file-level fallback
  const std::string d = t.String("distribution", {"normal", "uniform"});
  const NumberRule rule = relative ? NumberRule::Closed(0.0, 1.0, "relative, 0.1 = 10 %")
                                   : NumberRule::NonNegative(unit);
  if (d == "normal") {
    law.kind = DispersionLaw::Kind::kNormal;
    law.sigma = t.Number("sigma", rule);
    if (relative && law.sigma >= 1.0 / 3.0) {
      t.Problem("sigma", "a factor 1 + 3 sigma could reach 0", t.Given("sigma"),
                "sigma < 1/3 (the normal is truncated at 3 sigma)");
    }
  } else if (d == "uniform") {
    law.kind = DispersionLaw::Kind::kUniform;
    law.half_width = t.Number("half_width", rule);
    if (relative && law.half_width >= 1.0) {
      t.Problem("half_width", "a factor 1 - half_width could reach 0", t.Given("half_width"),
                "half_width < 1");
    }
  }
  return law;
}

// A state-vector table of measurement errors: h_m, w_mps, q_deg_s, theta_deg, u_mps (or their
// rates), SI after conversion.
StateVector ReadStateErrors(TomlSection t, bool rates, bool sigma) {
  static constexpr const char* kStateKeys[kNumStates] = {"h_m", "w_mps", "q_deg_s", "theta_deg",
                                                         "u_mps"};
  static constexpr const char* kRateKeys[kNumStates] = {"hdot_mps", "wdot_mps2", "qdot_deg_s2",
                                                        "thetadot_deg_s", "udot_mps2"};
  static constexpr double kScale[kNumStates] = {1.0, 1.0, kDeg, kDeg, 1.0};
  StateVector v = StateVector::Zero();
  const NumberRule rule = sigma ? NumberRule::NonNegative() : NumberRule::Any();
  for (int i = 0; i < kNumStates; ++i) {
    v[i] = t.Number(rates ? kRateKeys[i] : kStateKeys[i], rule, 0.0) * kScale[i];
  }
  return v;
}

}  // namespace

PlantSpec ReadPlant(TomlSection plant) {
  PlantSpec p;
  TomlSection a = plant.Table("actuators");
  ActuatorSpec& act = p.actuators;
  act.elevator.tau_s = a.Number("elevator_tau_s", NumberRule::NonNegative("s"), 0.0);
  act.throttle.tau_s = a.Number("throttle_tau_s", NumberRule::NonNegative("s"), 0.0);
  if (a.Has("elevator_rate_deg_s")) {
    act.elevator.rate_limit =
        a.Number("elevator_rate_deg_s", NumberRule::Positive("deg/s")) * kDeg;
    if (!(act.elevator.tau_s > 0.0)) {
      a.Problem("elevator_rate_deg_s", "a rate limit needs a lag", a.Given("elevator_rate_deg_s"),
                "elevator_tau_s > 0 with it (a rate limit alone is a discontinuous ODE)");
    }
  }
  if (a.Has("throttle_rate_per_s")) {
    act.throttle.rate_limit = a.Number("throttle_rate_per_s", NumberRule::Positive("1/s"));
    if (!(act.throttle.tau_s > 0.0)) {
      a.Problem("throttle_rate_per_s", "a rate limit needs a lag", a.Given("throttle_rate_per_s"),
                "throttle_tau_s > 0 with it (a rate limit alone is a discontinuous ODE)");
    }
  }
  TomlSection s = plant.Table("sensors");
  p.sensors.sigma = ReadStateErrors(s.Table("noise"), false, true);
  p.sensors.bias = ReadStateErrors(s.Table("bias"), false, false);
  p.sensors.rate_sigma = ReadStateErrors(s.Table("rate_noise"), true, true);
  p.sensors.rate_bias = ReadStateErrors(s.Table("rate_bias"), true, false);
  TomlSection t = plant.Table("turbulence");
  if (t.exists() || t.Has("intensity") || t.Has("sigma_mps")) {
    const std::string level =
        t.String("intensity", {"none", "light", "moderate", "severe", "sigma"});
    if (level != "none" && !level.empty()) {
      p.turbulence.enabled = true;
      p.turbulence.intensity = *ParseTurbulenceIntensity(level);
      if (p.turbulence.intensity == TurbulenceIntensity::kGivenSigma) {
        p.turbulence.sigma_mps = t.Number("sigma_mps", NumberRule::NonNegative("m/s"));
      }
    }
    if (level != "sigma" && t.Has("sigma_mps")) {
      t.Problem("sigma_mps", "only with intensity = \"sigma\"", t.Given("sigma_mps"),
                "intensity = \"sigma\"");
    }
  }
  return p;
}

DispersionSpec ReadDispersions(TomlSection d) {
  DispersionSpec spec;
  for (int g = 0; g < kNumDispersionGroups; ++g) {
    const bool relative = g != static_cast<int>(DispersionGroup::kIceOnset);
    spec.laws[g] = ReadLaw(d, kDispersionKeys[g], relative, relative ? "" : "s");
  }
  return spec;
}

std::vector<DesignModelReading> ReadDesignModels(TomlSection ctl, bool an_ndi) {
  std::vector<DesignModelReading> out;
  const toml::node* n = ctl.Raw("design_model");
  if (n == nullptr) return {DesignModelReading{}};
  std::vector<TomlSection> tables;
  const bool list = n->is_array();
  if (list) {
    tables = ctl.TableArray("design_model");
  } else {
    tables.push_back(ctl.Table("design_model"));
  }
  static const std::regex kLabel("[A-Za-z0-9][A-Za-z0-9_.-]*");
  std::set<std::string> labels;
  for (TomlSection& t : tables) {
    DesignModelReading r;
    DesignModelSpec& m = r.spec;
    const std::string aero = t.String("aero", {"nominal", "plant"}, "nominal");
    m.aero = aero == "plant" ? DesignAero::kPlant : DesignAero::kNominal;
    if (an_ndi) {
      for (const char* k : {"ice", "kappa_factor", "delay_s", "actuators"}) {
        if (t.Has(k)) {
          t.Problem(k, "not for an_ndi", t.Given(k),
                    "for an_ndi only `aero`: its nominal model is the clean aircraft and its "
                    "adaptation learns the ice (docs/plant.md)");
        }
      }
    } else {
      const std::string ice = t.String("ice", {"exact", "none", "estimated"}, "exact");
      m.ice = *ParseDesignIce(ice);
      if (m.ice == DesignIce::kEstimated) {
        m.kappa_factor = t.Number("kappa_factor", NumberRule::Positive(), 1.0);
        m.delay_s = t.Number("delay_s", NumberRule::NonNegative("s"), 0.0);
      } else {
        for (const char* k : {"kappa_factor", "delay_s"}) {
          if (t.Has(k)) {
            t.Problem(k, "only with ice = \"estimated\"", t.Given(k), "ice = \"estimated\"");
          }
        }
      }
      m.actuators = t.Bool("actuators", false);
      if (m.actuators) {
        m.actuator_rate_weight =
            t.Number("actuator_rate_weight", NumberRule::NonNegative(), m.actuator_rate_weight);
      } else if (t.Has("actuator_rate_weight")) {
        t.Problem("actuator_rate_weight", "only with actuators = true",
                  t.Given("actuator_rate_weight"), "actuators = true");
      }
    }
    if (list) {
      r.label = t.String("label");
      if (!r.label.empty() && !std::regex_match(r.label, kLabel)) {
        t.Problem("label", "not usable in a variant name", t.Given("label"),
                  "letters, digits, '_', '.', '-', starting with a letter or digit");
      } else if (!r.label.empty() && !labels.insert(r.label).second) {
        t.Problem("label", "duplicate design_model label", t.Given("label"),
                  "a label unique in the list");
      }
    } else if (t.Has("label")) {
      t.String("label");
    }
    out.push_back(std::move(r));
  }
  return out;
}

}  // namespace icestab::detail
