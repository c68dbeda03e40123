// SPDX-License-Identifier: GPL-3.0-or-later
#include "icestab/campaign/scenario.hpp"

#include <map>
#include <numbers>
#include <regex>
#include <set>

#include "icestab/common/toml_reader.hpp"

namespace icestab {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

const std::vector<std::string> kConfigurations = {"none", "wing", "tail", "wing_and_tail",
                                                  "wing_and_tail_uiuc"};
const std::vector<std::string> kLaws = {"scaled", "literal"};
const std::vector<std::string> kControllers = {"open_loop"};

TrimOptions ReadTrim(TomlSection s) {
  TrimOptions t;
  t.altitude_m = s.Number("altitude_m", NumberRule::Closed(-500.0, kIsaTropopause, "m"),
                          t.altitude_m);
  t.airspeed_mps = s.Number("airspeed_mps", NumberRule::Closed(1.0, 300.0, "m/s"),
                            t.airspeed_mps);
  t.alpha_max_rad = s.Number("alpha_max_deg", NumberRule::Closed(0.0, 45.0, "deg"),
                             t.alpha_max_rad / kDeg) * kDeg;
  return t;
}

SimulationOptions ReadSimulation(TomlSection s) {
  SimulationOptions o;
  o.dt_s = s.Number("dt", NumberRule::Closed(1e-5, 10.0, "s"), o.dt_s);
  o.t_end_s = s.Number("t_end", NumberRule::Closed(1e-5, 1e6, "s"), o.t_end_s);
  o.stall_alpha_rad = s.Number("stall_alpha_deg", NumberRule::Closed(1.0, 60.0, "deg"),
                               o.stall_alpha_rad / kDeg) * kDeg;
  o.min_airspeed_mps = s.Number("min_airspeed_mps", NumberRule::Positive("m/s"),
                                o.min_airspeed_mps);
  o.max_airspeed_mps = s.Number("max_airspeed_mps", NumberRule::Positive("m/s"),
                                o.max_airspeed_mps);
  o.min_altitude_m = s.Number("min_altitude_m", NumberRule::Any("m"), o.min_altitude_m);
  o.max_altitude_m = s.Number("max_altitude_m", NumberRule::Any("m"), o.max_altitude_m);
  if (o.t_end_s < o.dt_s) {
    s.Problem("t_end", "shorter than one step", s.Given("t_end"),
              "t_end >= dt = " + s.Given("dt"));
  } else if (std::string p = o.Validate(); !p.empty()) {
    s.Problem("dt", p, s.Given("dt"), "see docs/campaign-format.md, [simulation]");
  }
  return o;
}

IcingSchedule ReadIcing(TomlSection s) {
  IcingSchedule i;
  i.configuration =
      *ParseIcingConfiguration(s.String("configuration", kConfigurations, "wing_and_tail"));
  i.law = *ParseIcingLaw(s.String("law", kLaws, "scaled"));
  i.allow_extrapolation = s.Bool("allow_extrapolation", false);
  i.kappa = s.Number("kappa", NumberRule::NonNegative(), i.kappa);
  if (!i.allow_extrapolation && (i.kappa < 1.0 || i.kappa > 3.0)) {
    s.Problem("kappa", "outside the paper's icing severity range", s.Given("kappa"),
              "a number in [1, 3], or any kappa >= 0 with allow_extrapolation = true");
  }
  i.start_s = s.Number("t1", NumberRule::Any("s"), i.start_s);
  i.duration_s = s.Number("duration", NumberRule::NonNegative("s"), i.duration_s);
  return i;
}

}  // namespace

ScenarioFile LoadScenarioFile(const std::filesystem::path& path) {
  TomlDocument doc(path);
  TomlSection root = doc.Root();
  ScenarioFile file;
  file.path = path;
  file.description = root.String("description", {}, "");

  // Aircraft files are loaded once each; their own problems are reported with their own file.
  std::map<std::filesystem::path, std::shared_ptr<const Aircraft>> aircraft_cache;
  std::vector<InputProblem> aircraft_problems;
  auto load_aircraft = [&](TomlSection section, Scenario* sc) {
    const std::string named = section.String("aircraft");
    if (named.empty()) return;
    const auto resolved = ResolveInputPath(named, path);
    if (!resolved) {
      section.Problem("aircraft", "aircraft file not found", section.Given("aircraft"),
                      "a path to an aircraft TOML file, absolute or relative to the working "
                      "directory or to this file's folder or one of its parents");
      return;
    }
    sc->aircraft_path = *resolved;
    auto it = aircraft_cache.find(*resolved);
    if (it == aircraft_cache.end()) {
      std::shared_ptr<const Aircraft> ac;
      try {
        ac = std::make_shared<const Aircraft>(LoadAircraft(*resolved));
      } catch (const InputError& e) {
        aircraft_problems.insert(aircraft_problems.end(), e.problems().begin(),
                                 e.problems().end());
      }
      it = aircraft_cache.emplace(*resolved, ac).first;
    }
    sc->aircraft = it->second;
  };

  TomlSection trim = root.Table("trim");
  TomlSection simulation = root.Table("simulation");
  TomlSection icing = root.Table("icing");
  std::vector<TomlSection> tables = root.TableArray("scenario", true);
  std::set<std::string> names;
  static const std::regex kNamePattern("[A-Za-z0-9][A-Za-z0-9_.-]*");
  // Without any [[scenario]], the file-level sections are still validated, as one unnamed
  // scenario that is not kept.
  const bool none = tables.empty();
  if (none) tables.emplace_back(&doc, nullptr, "scenario", nullptr);
  for (TomlSection& st : tables) {
    TomlSection s = st.WithFallback(root);
    Scenario sc;
    if (!none) sc.name = st.String("name");
    if (!sc.name.empty() && !std::regex_match(sc.name, kNamePattern)) {
      st.Problem("name", "not usable as a folder name", st.Given("name"),
                 "letters, digits, '_', '.', '-', starting with a letter or digit");
    } else if (!sc.name.empty() && !names.insert(sc.name).second) {
      st.Problem("name", "duplicate scenario name", st.Given("name"), "a name unique in the file");
    }
    sc.controller = s.String("controller", kControllers, "open_loop");
    load_aircraft(s, &sc);
    sc.trim = ReadTrim(st.Table("trim").WithFallback(trim));
    sc.simulation = ReadSimulation(st.Table("simulation").WithFallback(simulation));
    sc.icing = ReadIcing(st.Table("icing").WithFallback(icing));
    if (!none) file.scenarios.push_back(std::move(sc));
  }
  // Keys read at the top level only as fallbacks still count as known there.
  try {
    doc.Finish();
  } catch (const InputError& e) {
    std::vector<InputProblem> all = e.problems();
    all.insert(all.end(), aircraft_problems.begin(), aircraft_problems.end());
    throw InputError(std::move(all));
  }
  if (!aircraft_problems.empty()) throw InputError(std::move(aircraft_problems));
  return file;
}

}  // namespace icestab
