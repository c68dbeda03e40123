// SPDX-License-Identifier: GPL-3.0-or-later
#include "icestab/campaign/manifest.hpp"

#include <algorithm>
#include <cstdio>
#include <cmath>
#include <ctime>
#include <stdexcept>

#include "icestab/common/json.hpp"
#include "icestab/version.hpp"

namespace icestab {
namespace {

namespace fs = std::filesystem;
using Json = nlohmann::ordered_json;

std::string Str(std::string_view s) { return std::string(s); }

}  // namespace

std::int64_t ShardSpec::RunsOf(std::int64_t run_count) const {
  if (!active()) return run_count;
  const std::int64_t first = index - 1;
  return run_count > first ? (run_count - 1 - first) / count + 1 : 0;
}

std::string ShardSpec::Name() const {
  return std::to_string(index) + "/" + std::to_string(count);
}

std::string HashHex(std::uint64_t hash) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(hash));
  return buf;
}

std::string UtcNow() {
  const std::time_t now = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&now, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

// What makes the variant's plant differ from the nominal aircraft (laws, not draws: those are
// per run, in runs.csv). Non-finite rate limits (none) are null.
Json PlantManifest(const PlantSpec& p, const DispersionSpec& d) {
  Json dispersions = Json::object();
  for (int g = 0; g < kNumDispersionGroups; ++g) {
    const DispersionLaw& law = d.laws[g];
    if (law.kind == DispersionLaw::Kind::kNormal) {
      dispersions[kDispersionKeys[g]] = {{"distribution", "normal"}, {"sigma", law.sigma}};
    } else if (law.kind == DispersionLaw::Kind::kUniform) {
      dispersions[kDispersionKeys[g]] = {{"distribution", "uniform"},
                                         {"half_width", law.half_width}};
    }
  }
  auto channel = [](const ActuatorChannel& c) {
    return Json{{"tau_s", c.tau_s}, {"rate_limit", c.rate_limit}};
  };
  auto vec = [](const StateVector& v) { return Json(std::vector<double>(v.data(), v.data() + 5)); };
  Json j;
  j["dispersions"] = dispersions;
  j["actuators"] = {{"elevator", channel(p.actuators.elevator)},
                    {"throttle", channel(p.actuators.throttle)}};
  j["sensors"] = {{"noise", vec(p.sensors.sigma)},
                  {"bias", vec(p.sensors.bias)},
                  {"rate_noise", vec(p.sensors.rate_sigma)},
                  {"rate_bias", vec(p.sensors.rate_bias)}};
  j["turbulence"] = p.turbulence.enabled
                        ? Json{{"intensity", Str(ToString(p.turbulence.intensity))},
                               {"sigma_mps", p.turbulence.sigma_mps}}
                        : Json{{"intensity", "none"}};
  return j;
}

Json VariantManifest(const CampaignVariant& v, std::int64_t first_run_id) {
  const FlightSpec& sc = v.scenario;
  Json j;
  j["name"] = sc.name;
  j["controller"] = Str(ControllerName(sc.controller));
  j["aircraft"] = sc.aircraft_path.string();
  j["trim_altitude_m"] = sc.trim.altitude_m;
  j["trim_airspeed_mps"] = sc.trim.airspeed_mps;
  j["dt_s"] = sc.loop.simulation.dt_s;
  j["t_end_s"] = sc.loop.simulation.t_end_s;
  j["icing_configuration"] = Str(ToString(sc.icing.configuration));
  j["icing_law"] = Str(ToString(sc.icing.law));
  j["icing_t1_s"] = sc.icing.start_s;
  j["icing_duration_s"] = sc.icing.duration_s;
  // The design keys ARS-LQR and LTV-MPC share (LTV-MPC designs with ARS-LQR's options).
  auto design = [&](const ArsLqrOptions& o, const std::string& weights_preset) {
    j["structure"] = Str(ToString(o.structure));
    j["weights"] = weights_preset;
    j["Q"] = Json(std::vector<double>(o.weights.q.begin(), o.weights.q.end()));
    j["R"] = Json(std::vector<double>(o.weights.r.begin(), o.weights.r.end()));
    j["lambda_mode"] = Str(ToString(o.lambda.mode));
    j["lambda_gain"] = o.lambda.gain;
    j["lambda_floor"] = o.lambda.floor;
  };
  auto references = [&] {
    j["h_ref_m"] = sc.loop.h_ref_m;
    j["u_ref_mps"] = sc.loop.u_ref_mps;
  };
  auto design_model = [](const DesignModelSpec& dm) {
    return Json{{"ice", Str(ToString(dm.ice))},
                {"kappa_factor", dm.kappa_factor},
                {"delay_s", dm.delay_s},
                {"aero", Str(ToString(dm.aero))},
                {"actuators", dm.actuators}};
  };
  if (const auto* a = std::get_if<ArsLqrSpec>(&sc.controller)) {
    design(a->options, a->weights_preset);
    j["control_update"] = Str(ToString(sc.loop.update));
    references();
    j["design_model"] = design_model(a->design_model);
  } else if (const auto* n = std::get_if<AnNdiSpec>(&sc.controller)) {
    j["design_model"] = {{"aero", Str(ToString(n->nominal_aero))}};
  } else if (const auto* m = std::get_if<LtvMpcSpec>(&sc.controller)) {
    design(m->design, m->weights_preset);
    references();
    const LtvMpcOptions& p = m->options;
    auto limit = [](double v) { return std::isnan(v) ? Json(nullptr) : Json(v); };
    j["mpc"] = {{"horizon_steps", p.horizon_steps},
                {"sample_s", p.sample_s},
                {"elevator_rate_limit_rad_s", p.elevator_rate_limit_rad_s},
                {"throttle_rate_limit_per_s", p.throttle_rate_limit_per_s},
                {"elevator_min_rad", limit(p.elevator_min_rad)},
                {"elevator_max_rad", limit(p.elevator_max_rad)},
                {"throttle_min", limit(p.throttle_min)},
                {"throttle_max", limit(p.throttle_max)},
                {"qp_form", Str(ToString(p.qp.kkt_form))}};
    j["design_model"] = design_model(m->design_model);
  }
  j["plant"] = PlantManifest(sc.plant, v.dispersions);
  j["analysis"] = {{"margins", sc.loop.margins},
                   {"ltv", sc.loop.ltv},
                   {"ltv_window_s", sc.loop.ltv_options.window_s},
                   {"ltv_window_stride_s", sc.loop.ltv_options.window_stride_s},
                   {"optimal_bound", sc.loop.optimal_bound}};
  j["first_run_id"] = first_run_id;
  j["kappas"] = v.kappas;
  j["steps"] = v.steps;
  return j;
}

void WriteManifest(const fs::path& dir, const Campaign& c, const StoreCounts& counts,
                   const std::string& started_utc, const std::string& finished_utc,
                   const ShardSpec& shard) {
  Json j;
  j["format"] = "icestab-results-1";
  // The window series' format, in a store whose campaign has the time-varying analysis
  // (docs/results-format.md, "Window series"): readers tell a store written before the series
  // were kept (no key) from one whose series files are missing (damaged).
  const bool ltv = std::any_of(c.variants.begin(), c.variants.end(), [](const CampaignVariant& v) {
    return v.scenario.loop.ltv && std::holds_alternative<ArsLqrSpec>(v.scenario.controller);
  });
  if (ltv) j["ltv_windows"] = kLtvWindowsFormat;
  j["campaign_name"] = c.name;
  j["campaign_file"] = c.path.string();
  j["campaign_fnv1a64"] = HashHex(c.hash);
  j["icestab_version"] = kVersion;
  j["git_commit"] = kGitCommit;
  j["seed"] = c.seed;
  j["started_utc"] = started_utc;
  j["finished_utc"] = finished_utc;
  j["complete"] = counts.done == counts.total;
  j["runs_total"] = counts.total;
  j["runs_done"] = counts.done;
  j["status_counts"] = Json::object();
  for (const auto& [status, n] : counts.status_counts) j["status_counts"][status] = n;
  j["variants"] = Json::array();
  for (std::size_t v = 0; v < c.variants.size(); ++v) {
    j["variants"].push_back(VariantManifest(c.variants[v], c.variant_offsets[v]));
  }
  // What the figure script needs to label the initial-condition axes (it reads no TOML).
  j["initial_conditions"] = {
      {"count", c.initial_conditions.count},
      {"third_dimension", c.initial_conditions.third_is_w ? "w_mps" : "alpha_rad"}};
  j["campaign_text"] = c.text;
  // Last, so that the merged store's manifest is a shard's without it (icestab merge).
  if (shard.active()) {
    const std::int64_t shard_total = shard.RunsOf(counts.total);
    j["shard"] = {{"index", shard.index},
                  {"count", shard.count},
                  {"runs_total", shard_total},
                  {"runs_done", counts.done},
                  {"complete", counts.done == shard_total}};
  }
  WriteJsonFile(dir / "manifest.json", j);
}

ManifestSummary ReadManifest(const fs::path& dir) {
  const fs::path path = dir / "manifest.json";
  const nlohmann::json j = ReadJsonFile(path);
  ManifestSummary m;
  try {
    m.runs_total = j.at("runs_total").get<std::int64_t>();
    m.runs_done = j.at("runs_done").get<std::int64_t>();
    m.complete = j.at("complete").get<bool>();
    const std::string hash = j.at("campaign_fnv1a64").get<std::string>();
    if (hash.empty() || hash.size() > 16 ||
        hash.find_first_not_of("0123456789abcdefABCDEF") != std::string::npos) {
      throw std::runtime_error("campaign_fnv1a64 is \"" + hash +
                               "\", not a hexadecimal 64-bit hash");
    }
    m.campaign_hash = std::stoull(hash, nullptr, 16);
    m.git_commit = j.at("git_commit").get<std::string>();
    m.started_utc = j.at("started_utc").get<std::string>();
    m.ltv_windows_format = j.value("ltv_windows", std::string());
    if (j.contains("shard")) {
      m.shard.index = j.at("shard").at("index").get<int>();
      m.shard.count = j.at("shard").at("count").get<int>();
    }
    if (m.runs_total < 0 || m.runs_done < 0 || m.runs_done > m.runs_total) {
      throw std::runtime_error("runs_done " + std::to_string(m.runs_done) + " of runs_total " +
                               std::to_string(m.runs_total) +
                               ": counts must satisfy 0 <= runs_done <= runs_total");
    }
    // runs_total is the campaign's expansion (campaign.hpp): Σ over the variants of
    // |kappas| · |steps| · initial_conditions.count, each variant's ids from its first_run_id
    // (checked when the manifest has them all: every store this format's writers made).
    const auto has_counts = [&j] {
      if (!j.contains("variants") || !j.contains("initial_conditions") ||
          !j.at("variants").is_array()) {
        return false;
      }
      for (const nlohmann::json& v : j.at("variants")) {
        if (!v.contains("first_run_id") || !v.contains("kappas") || !v.contains("steps")) {
          return false;
        }
      }
      return true;
    };
    if (has_counts()) {
      const std::int64_t ics = j.at("initial_conditions").at("count").get<std::int64_t>();
      std::int64_t expected = 0;
      for (std::size_t v = 0; v < j.at("variants").size(); ++v) {
        const nlohmann::json& variant = j.at("variants")[v];
        const std::int64_t first = variant.at("first_run_id").get<std::int64_t>();
        if (first != expected) {
          throw std::runtime_error("variants[" + std::to_string(v) + "].first_run_id is " +
                                   std::to_string(first) + ", the variants before it have " +
                                   std::to_string(expected) + " runs");
        }
        std::int64_t runs = 0;
        if (ics < 0 ||
            __builtin_mul_overflow(static_cast<std::int64_t>(variant.at("kappas").size()),
                                   static_cast<std::int64_t>(variant.at("steps").size()),
                                   &runs) ||
            __builtin_mul_overflow(runs, ics, &runs) ||
            __builtin_add_overflow(expected, runs, &expected)) {
          throw std::runtime_error("initial_conditions.count " + std::to_string(ics) +
                                   " and the variants' kappas and steps give no run count");
        }
      }
      if (expected != m.runs_total) {
        throw std::runtime_error("runs_total is " + std::to_string(m.runs_total) +
                                 ", but its variants' kappas x steps x initial_conditions.count "
                                 "make " + std::to_string(expected) + " runs");
      }
    }
    if (m.shard.active()) {
      if (m.shard.count < 1 || m.shard.index < 1 || m.shard.index > m.shard.count) {
        throw std::runtime_error("shard " + m.shard.Name() + " is not K/N with 1 <= K <= N");
      }
      if (m.runs_done > m.shard.RunsOf(m.runs_total)) {
        throw std::runtime_error("runs_done " + std::to_string(m.runs_done) + " is more than "
                                 "shard " + m.shard.Name() + "'s " +
                                 std::to_string(m.shard.RunsOf(m.runs_total)) + " runs");
      }
    }
    // status_counts: runs per status, non-negative, adding up to runs_done (runs.csv's
    // statuses are checked against them by ResultsReader).
    const nlohmann::json& statuses = j.at("status_counts");
    if (!statuses.is_object()) throw std::runtime_error("status_counts is not an object");
    std::int64_t counted = 0;
    for (const auto& [status, value] : statuses.items()) {
      const std::int64_t n = value.get<std::int64_t>();
      if (n < 0 || __builtin_add_overflow(counted, n, &counted)) {
        throw std::runtime_error("status_counts." + status + " is " + value.dump() +
                                 ", not a count of runs");
      }
      if (n > 0) m.status_counts[status] = n;
    }
    if (counted != m.runs_done) {
      throw std::runtime_error("status_counts add up to " + std::to_string(counted) +
                               " runs, but runs_done is " + std::to_string(m.runs_done));
    }
    if (m.complete != (m.runs_done == m.runs_total)) {
      throw std::runtime_error(std::string("complete is ") + (m.complete ? "true" : "false") +
                               " with runs_done " + std::to_string(m.runs_done) + " of " +
                               std::to_string(m.runs_total));
    }
  } catch (const std::exception& e) {
    throw std::runtime_error(path.string() + ": not an icestab results manifest: " + e.what());
  }
  return m;
}

}  // namespace icestab
