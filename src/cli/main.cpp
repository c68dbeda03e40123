// SPDX-License-Identifier: GPL-3.0-or-later
// The icestab command line: a thin layer that parses flags, calls the library and prints.
// Exit codes: 0 success; 1 bad input (file, flag); 2 the work could not be done (I/O, a trim
// that does not exist).

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <numbers>
#include <string>

#include <CLI/CLI.hpp>

#include "icestab/campaign/scenario.hpp"
#include "icestab/campaign/scenario_run.hpp"
#include "icestab/common/input_error.hpp"
#include "icestab/common/text.hpp"
#include "icestab/common/toml_reader.hpp"
#include "icestab/model/aircraft.hpp"
#include "icestab/model/trim.hpp"
#include "icestab/version.hpp"

namespace {

namespace fs = std::filesystem;
constexpr double kRadToDeg = 180.0 / std::numbers::pi;
constexpr int kExitBadInput = 1;
constexpr int kExitFailed = 2;
constexpr const char* kDefaultAircraft = "campaigns/aircraft/twin_otter.toml";

int RunTrim(const std::string& aircraft_file, double altitude_m, double airspeed_mps,
            bool json) {
  const auto resolved = icestab::ResolveInputPath(aircraft_file, fs::current_path() / "x");
  const icestab::Aircraft ac = icestab::LoadAircraft(resolved ? *resolved : fs::path(aircraft_file));
  icestab::TrimOptions options;
  options.altitude_m = altitude_m;
  options.airspeed_mps = airspeed_mps;
  if (std::string problem = options.Validate(); !problem.empty()) {
    std::cerr << "icestab trim: " << problem << "\n";
    return kExitBadInput;
  }
  const icestab::TrimResult t = icestab::Trim(ac, ac.aero, options);
  if (json) {
    std::cout << "{\"alpha_deg\": " << icestab::JsonNumber(t.alpha_rad * kRadToDeg)
              << ", \"theta_deg\": " << icestab::JsonNumber(t.theta_rad * kRadToDeg)
              << ", \"u_mps\": " << icestab::JsonNumber(t.x[icestab::kU])
              << ", \"w_mps\": " << icestab::JsonNumber(t.x[icestab::kW])
              << ", \"delta_e_rad\": " << icestab::JsonNumber(t.delta_e_rad)
              << ", \"delta_t\": " << icestab::JsonNumber(t.delta_t)
              << ", \"residual\": " << icestab::JsonNumber(t.residual) << "}\n";
  } else {
    std::printf("Trim of %s\n  at h = %.1f m, V = %.3f m/s (ISA)\n", ac.name.c_str(), altitude_m,
                airspeed_mps);
    std::printf("  alpha    = %10.4f deg\n", t.alpha_rad * kRadToDeg);
    std::printf("  theta    = %10.4f deg\n", t.theta_rad * kRadToDeg);
    std::printf("  u        = %10.4f m/s\n", t.x[icestab::kU]);
    std::printf("  w        = %10.4f m/s\n", t.x[icestab::kW]);
    std::printf("  delta_e  = %10.5f rad\n", t.delta_e_rad);
    std::printf("  delta_t  = %10.5f\n", t.delta_t);
    std::printf("  residual = %10.3e (|f(x, u)|_2)\n", t.residual);
    std::printf("  status   = %s (%s)\n", std::string(icestab::ToString(t.status)).c_str(),
                t.message.c_str());
  }
  if (t.status != icestab::TrimStatus::kOk) {
    std::cerr << "icestab trim: " << t.message << "\n";
    return kExitFailed;
  }
  return 0;
}

int RunSimulate(const std::string& file, std::string out_dir) {
  const icestab::ScenarioFile sf = icestab::LoadScenarioFile(file);
  if (out_dir.empty()) out_dir = (fs::path("results") / fs::path(file).stem()).string();
  std::printf("%-20s %-10s %12s %12s %12s\n", "scenario", "status", "dh [m]", "dV [m/s]",
              "dalpha [deg]");
  int failed = 0;
  for (const icestab::Scenario& sc : sf.scenarios) {
    const icestab::ScenarioOutcome outcome = icestab::RunScenario(sc);
    icestab::WriteScenarioOutputs(out_dir, sc, outcome);
    const icestab::EndChanges c = icestab::ComputeEndChanges(outcome.run.samples);
    std::printf("%-20s %-10s %12.2f %12.3f %12.3f\n", sc.name.c_str(), outcome.status.c_str(),
                c.delta_h_m, c.delta_v_mps, c.delta_alpha_deg);
    if (outcome.status != "ok") {
      ++failed;
      std::printf("  %s\n", outcome.message.c_str());
    }
  }
  std::printf("%zu scenarios, %d not ok. Outputs: %s/<scenario>/{timeseries.csv,summary.json}\n",
              sf.scenarios.size(), failed, out_dir.c_str());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"icestab — Monte Carlo stability analysis of ARS-LQR flight control under icing"};
  app.require_subcommand(1);
  app.set_version_flag("--version", std::string("icestab ") + icestab::kVersion + " (" +
                                        icestab::kGitCommit + ")");

  CLI::App* trim = app.add_subcommand("trim", "Level-flight trim (paper Table 5)");
  std::string aircraft = kDefaultAircraft;
  double altitude_m = 1713.0;
  double airspeed_mps = 57.303;
  bool json = false;
  trim->add_option("--aircraft", aircraft, "Aircraft TOML file")->capture_default_str();
  trim->add_option("--altitude", altitude_m, "Altitude (m)")
      ->capture_default_str()
      ->check(CLI::Range(-500.0, 11000.0));
  trim->add_option("--airspeed", airspeed_mps, "True airspeed (m/s)")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  trim->add_flag("--json", json, "Print one JSON object");

  CLI::App* simulate = app.add_subcommand("simulate", "Run the scenarios of a scenario file");
  std::string scenario_file;
  std::string out_dir;
  simulate->add_option("SCENARIO", scenario_file, "Scenario TOML file")->required();
  simulate->add_option("--out", out_dir, "Output folder (default results/<file stem>)");

  CLI11_PARSE(app, argc, argv);
  try {
    if (trim->parsed()) return RunTrim(aircraft, altitude_m, airspeed_mps, json);
    if (simulate->parsed()) return RunSimulate(scenario_file, out_dir);
  } catch (const icestab::InputError& e) {
    std::cerr << "icestab: bad input:\n" << e.what() << "\n";
    return kExitBadInput;
  } catch (const std::exception& e) {
    std::cerr << "icestab: " << e.what() << "\n";
    return kExitFailed;
  }
  return 0;
}
