// SPDX-License-Identifier: GPL-3.0-or-later
// Campaign and scenario files (docs/campaign-format.md): one loader for both.
#include "icestab/campaign/campaign.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>
#include <numbers>
#include <regex>
#include <set>
#include <cstdio>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <string>

#include "icestab/common/random.hpp"
#include "icestab/common/io.hpp"
#include "icestab/common/toml_reader.hpp"
#include "plant_reader.hpp"

namespace icestab {
namespace {


constexpr double kDeg = std::numbers::pi / 180.0;

const std::vector<std::string> kConfigurations = {"none", "wing", "tail", "wing_and_tail",
                                                  "wing_and_tail_uiuc"};
const std::vector<std::string> kLaws = {"scaled", "literal"};
const std::vector<std::string> kControllers = {"open_loop", "ars_lqr", "an_ndi", "ltv_mpc"};
const std::vector<std::string> kAnNdiPresets = {"paper_climb", "paper_cruise"};
const std::vector<std::string> kAltitudeLaws = {"climb_rate", "pitch"};
const std::vector<std::string> kStructures = {"full", "sequential"};
const std::vector<std::string> kPresets = {"paper_cruise", "paper_climb", "tuned_sequential"};
const std::vector<std::string> kLambdaModes = {"mode_shift", "literal", "abscissa", "fixed"};
const std::vector<std::string> kUpdates = {"continuous", "discrete"};
// The LTV-MPC's QP forms (QpKktForm; docs/controller.md, "The QP of each sample").
const std::vector<std::string> kQpForms = {"condensed", "augmented", "normal_equations"};

// [controller] of an ars_lqr scenario (docs/campaign-format.md).
void ReadController(TomlSection s, ArsLqrSpec* spec, ClosedLoopOptions* loop) {
  ArsLqrOptions& a = spec->options;
  ClosedLoopOptions& c = *loop;
  a.structure = s.String("structure", kStructures, "full") == "sequential"
                    ? ServoStructure::kSequential
                    : ServoStructure::kFull;
  spec->weights_preset = s.String("weights", kPresets, "paper_cruise");
  a.weights = spec->weights_preset == "paper_climb"        ? PaperClimbWeights()
              : spec->weights_preset == "tuned_sequential" ? TunedSequentialWeights()
                                                           : PaperCruiseWeights();
  if (auto q = s.NumberList("q", NumberRule::NonNegative(), 7)) {
    if (q->size() == 7) {
      std::copy(q->begin(), q->end(), a.weights.q.begin());
      spec->weights_preset = "custom";
    } else if (!q->empty()) {
      s.Problem("q", "wrong length", s.Given("q"),
                "7 weights >= 0 over [h~, u~, h', w', q', theta', u'] (paper Table 8)");
    }
  }
  if (auto r = s.NumberList("r", NumberRule::Positive(), 2)) {
    if (r->size() == 2) {
      std::copy(r->begin(), r->end(), a.weights.r.begin());
      spec->weights_preset = "custom";
    } else if (!r->empty()) {
      s.Problem("r", "wrong length", s.Given("r"), "2 weights > 0 over [delta_e', delta_t']");
    }
  }
  a.weights.inner_integral =
      s.Number("inner_integral", NumberRule::NonNegative(), a.weights.inner_integral);
  a.weights.outer_r = s.Number("outer_r", NumberRule::NonNegative(), a.weights.outer_r);
  a.outer_uses_w = s.Bool("outer_uses_w", a.outer_uses_w);
  a.warm_start = s.Bool("warm_start", a.warm_start);
  a.warm_start_extrapolation = static_cast<int>(
      s.Integer("warm_start_extrapolation", 0, 2, a.warm_start_extrapolation));
  c.update = s.String("control_update", kUpdates, "continuous") == "discrete"
                 ? ControlUpdate::kDiscrete
                 : ControlUpdate::kContinuous;
  TomlSection l = s.Table("lambda");
  a.lambda.mode = *ParseLambdaMode(l.String("mode", kLambdaModes, "mode_shift"));
  a.lambda.gain = l.Number("gain", NumberRule::NonNegative(), a.lambda.gain);
  a.lambda.value = l.Number("value", NumberRule::NonNegative("1/s"), a.lambda.value);
  a.lambda.floor = l.Number("floor", NumberRule::NonNegative("1/s"), a.lambda.floor);
}

// [controller.an_ndi] of an an_ndi scenario (docs/campaign-format.md; readings of Table 7 in
// docs/controller.md).
void ReadAnNdi(TomlSection s, AnNdiSpec* spec) {
  spec->preset = s.String("preset", kAnNdiPresets, "paper_climb");
  AnNdiOptions& a = spec->options;
  a = spec->preset == "paper_cruise" ? PaperCruiseAnNdi() : PaperClimbAnNdi();
  a.k_u = s.Number("k_u", NumberRule::Positive("1/s"), a.k_u);
  a.k_h = s.Number("k_h", NumberRule::Positive(), a.k_h);
  a.k_theta = s.Number("k_theta", NumberRule::Positive("1/s"), a.k_theta);
  a.k_q = s.Number("k_q", NumberRule::Positive("1/s"), a.k_q);
  a.altitude_law = s.String("altitude_law", kAltitudeLaws, "climb_rate") == "pitch"
                       ? AltitudeLaw::kPitch
                       : AltitudeLaw::kClimbRate;
  a.max_climb_rate_mps =
      s.Number("max_climb_rate", NumberRule::Positive("m/s"), a.max_climb_rate_mps);
  a.max_pitch_command_rad =
      s.Number("max_pitch_command_deg", NumberRule::Closed(0.1, 45.0, "deg"),
               a.max_pitch_command_rad / kDeg) * kDeg;
  auto triple = [&](const char* key, const NumberRule& rule, std::array<double, 3>* out,
                    const char* allowed) {
    if (auto v = s.NumberList(key, rule, 3)) {
      if (v->size() == 3) {
        std::copy(v->begin(), v->end(), out->begin());
      } else if (!v->empty()) {
        s.Problem(key, "wrong length", s.Given(key), allowed);
      }
    }
  };
  triple("k_a", NumberRule::Positive("1/s"), &a.k_a, "3 gains > 0 over [u, w, q] (Eq. 23)");
  triple("k_b", NumberRule::NonNegative("1/s"), &a.k_b, "3 gains >= 0 over [u, w, q] (Eq. 30)");
  triple("p", NumberRule::Positive(), &a.p, "3 entries > 0 of P over [u, w, q] (Eq. 28)");
  a.gamma = s.Number("gamma", NumberRule::Positive(), a.gamma);
  a.sigma = s.Number("sigma", NumberRule::NonNegative(), a.sigma);
  if (auto v = s.NumberList("widths", NumberRule::Positive(), 4)) {
    if (v->size() == 4) {
      std::copy(v->begin(), v->end(), a.widths.begin());
    } else if (!v->empty()) {
      s.Problem("widths", "wrong length", s.Given("widths"), "4 divisors > 0 (Eq. 27)");
    }
  }
  if (auto v = s.NumberList("zscore_floor", NumberRule::Positive(), 6)) {
    if (v->size() == 6) {
      std::copy(v->begin(), v->end(), a.zscore_floor.begin());
    } else if (!v->empty()) {
      s.Problem("zscore_floor", "wrong length", s.Given("zscore_floor"),
                "6 floors > 0 over [u, w, q, theta, delta_e, delta_t]");
    }
  }
  a.adapt = s.Bool("adapt", a.adapt);
  spec->substeps = static_cast<int>(s.Integer("substeps", 1, 64, spec->substeps));
}

// The LTV-MPC's own keys of an ltv_mpc scenario's [controller] (docs/campaign-format.md; the
// servo model's keys are ARS-LQR's, read by ReadController).
void ReadLtvMpc(TomlSection s, LtvMpcOptions* o) {
  o->horizon_steps = static_cast<int>(s.Integer("horizon_steps", 1, 1000, o->horizon_steps));
  o->sample_s = s.Number("sample_s", NumberRule::NonNegative("s, 0: the simulation step"),
                         o->sample_s);
  o->elevator_rate_limit_rad_s =
      s.Number("elevator_rate_limit_deg_s", NumberRule::Positive("deg/s"),
               o->elevator_rate_limit_rad_s / kDeg) * kDeg;
  o->throttle_rate_limit_per_s =
      s.Number("throttle_rate_limit_per_s", NumberRule::Positive("1/s"),
               o->throttle_rate_limit_per_s);
  const std::string form = s.String("qp_form", kQpForms, std::string(ToString(o->qp.kkt_form)));
  o->qp.kkt_form = form == "augmented"          ? QpKktForm::kAugmented
                   : form == "normal_equations" ? QpKktForm::kNormalEquations
                                                : QpKktForm::kCondensed;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  auto optional = [&](const char* key, const NumberRule& rule, double scale) {
    if (!s.Has(key)) {
      s.Raw(key);  // a known key even when absent (the unknown-key suggestions)
      return nan;
    }
    return s.Number(key, rule, 0.0) * scale;
  };
  o->elevator_min_rad = optional("elevator_min_deg", NumberRule::Closed(-90.0, 90.0, "deg"), kDeg);
  o->elevator_max_rad = optional("elevator_max_deg", NumberRule::Closed(-90.0, 90.0, "deg"), kDeg);
  o->throttle_min = optional("throttle_min", NumberRule::Closed(0.0, 1.0), 1.0);
  o->throttle_max = optional("throttle_max", NumberRule::Closed(0.0, 1.0), 1.0);
  if (!std::isnan(o->elevator_min_rad) && !std::isnan(o->elevator_max_rad) &&
      !(o->elevator_min_rad < o->elevator_max_rad)) {
    s.Problem("elevator_max_deg", "not above elevator_min_deg", s.Given("elevator_max_deg"),
              "elevator_min_deg < elevator_max_deg");
  }
  if (!std::isnan(o->throttle_min) && !std::isnan(o->throttle_max) &&
      !(o->throttle_min < o->throttle_max)) {
    s.Problem("throttle_max", "not above throttle_min", s.Given("throttle_max"),
              "throttle_min < throttle_max");
  }
}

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
  i.start_s = s.Number("t1", NumberRule::Any("s"), i.start_s);
  i.duration_s = s.Number("duration", NumberRule::NonNegative("s"), i.duration_s);
  return i;
}


const std::vector<std::string> kDistributions = {"fixed", "uniform", "normal",
                                                 "truncated_normal"};

// κ: a number, a list, {from, to, count} (evenly spaced), or
// {distribution = "uniform", min, max, count} (drawn from the campaign seed).
std::vector<double> ReadKappa(TomlSection s, std::uint64_t seed, bool allow_extrapolation) {
  const char* kAllowed =
      "a number, a list of numbers, {from, to, count}, or {distribution = \"uniform\", min, "
      "max, count}; each in [1, 3] unless allow_extrapolation = true";
  const toml::node* n = s.Raw("kappa");
  std::vector<double> out;
  if (n == nullptr) return {1.0};
  auto check = [&](double v, const toml::node* where) {
    if (!std::isfinite(v) || v < 0.0 || (!allow_extrapolation && (v < 1.0 || v > 3.0))) {
      s.ProblemAt(where, "kappa",
                  v >= 0.0 && std::isfinite(v) ? "outside the paper's icing severity range"
                                               : "value out of range",
                  TomlSection::Text(*where),
                  "kappa in [1, 3], or any kappa >= 0 with allow_extrapolation = true");
      return false;
    }
    return true;
  };
  auto number = [](const toml::node& x, double* v) {
    if (const auto* i = x.as_integer()) {
      *v = static_cast<double>(i->get());
      return true;
    }
    if (const auto* d = x.as_floating_point()) {
      *v = d->get();
      return true;
    }
    return false;
  };
  double v = 0.0;
  if (number(*n, &v)) {
    if (check(v, n)) out.push_back(v);
  } else if (const toml::array* arr = n->as_array()) {
    if (arr->empty()) s.ProblemAt(n, "kappa", "empty list", "[]", kAllowed);
    for (const toml::node& x : *arr) {
      if (!number(x, &v)) {
        s.ProblemAt(&x, "kappa", "wrong type in list", TomlSection::Text(x), kAllowed);
      } else if (check(v, &x)) {
        out.push_back(v);
      }
    }
  } else if (n->is_table()) {
    TomlSection t = s.Table("kappa");
    const int count = static_cast<int>(t.Integer("count", 1, 1000000));
    if (t.Has("distribution")) {
      t.String("distribution", {"uniform"});
      const double lo = t.Number("min", NumberRule::NonNegative());
      const double hi = t.Number("max", NumberRule::NonNegative());
      if (!(lo <= hi)) {
        t.Problem("max", "below min", t.Given("max"), "max >= min");
        return out;
      }
      if (!check(lo, n) || !check(hi, n)) return out;
      Rng rng = Rng::Stream(seed, 0x6B61707061ull /* "kappa" */, 0);
      for (int k = 0; k < count; ++k) out.push_back(rng.Uniform(lo, hi));
    } else {
      const double from = t.Number("from", NumberRule::NonNegative());
      const double to = t.Number("to", NumberRule::NonNegative());
      if (!std::isfinite(from) || !std::isfinite(to) || !check(from, n) || !check(to, n)) {
        return out;
      }
      for (int k = 0; k < count; ++k) {
        out.push_back(count == 1 ? from : from + (to - from) * k / (count - 1.0));
      }
    }
  } else {
    s.ProblemAt(n, "kappa", "wrong type", TomlSection::Text(*n), kAllowed);
  }
  return out;
}

// N: an integer or a list of integers >= 1.
std::vector<int> ReadSteps(TomlSection s) {
  const char* kAllowed = "an integer >= 1 or a non-empty list of them (simulation steps)";
  const toml::node* n = s.Raw("steps");
  std::vector<int> out;
  if (n == nullptr) return {3};
  auto take = [&](const toml::node& x) {
    const auto* i = x.as_integer();
    if (i == nullptr || i->get() < 1 || i->get() > 1000000) {
      s.ProblemAt(&x, "steps", i == nullptr ? "wrong type" : "value out of range",
                  TomlSection::Text(x), kAllowed);
      return;
    }
    out.push_back(static_cast<int>(i->get()));
  };
  if (const toml::array* arr = n->as_array()) {
    if (arr->empty()) s.ProblemAt(n, "steps", "empty list", "[]", kAllowed);
    for (const toml::node& x : *arr) take(x);
  } else {
    take(*n);
  }
  return out;
}

Perturbation ReadPerturbation(TomlSection s, const char* key, double scale, const char* unit) {
  Perturbation p;
  s.Raw(key);  // known even when absent (suggestions for typos)
  if (!s.Has(key)) return p;
  TomlSection t = s.Table(key);
  if (!t.exists()) return p;
  const std::string d = t.String("distribution", kDistributions);
  const NumberRule any = NumberRule::Any(unit);
  if (d == "fixed") {
    p.kind = Perturbation::Kind::kFixed;
    p.value = t.Number("value", any) * scale;
  } else if (d == "uniform") {
    p.kind = Perturbation::Kind::kUniform;
    p.min = t.Number("min", any) * scale;
    p.max = t.Number("max", any) * scale;
    if (!(p.min <= p.max)) t.Problem("max", "below min", t.Given("max"), "max >= min");
  } else if (d == "normal" || d == "truncated_normal") {
    p.kind = d == "normal" ? Perturbation::Kind::kNormal : Perturbation::Kind::kTruncatedNormal;
    p.mean = t.Number("mean", any, 0.0) * scale;
    p.sigma = t.Number("sigma", NumberRule::Positive(unit)) * scale;
    if (p.kind == Perturbation::Kind::kTruncatedNormal) {
      p.min = t.Number("min", any) * scale;
      p.max = t.Number("max", any) * scale;
      if (!(p.min < p.max)) {
        t.Problem("max", "not above min", t.Given("max"), "max > min");
      } else if (p.mean < p.min || p.mean > p.max) {
        t.Problem("mean", "outside [min, max]", t.Given("mean"), "min <= mean <= max");
      }
    }
  }
  return p;
}

// Explicit initial conditions: a CSV file with header dh,du,dalpha_deg,dq_deg_s,dtheta_deg
// (or dw instead of dalpha_deg).
std::vector<IcDelta> ReadIcCsv(TomlSection s, const std::filesystem::path& campaign_path,
                               bool* third_is_w) {
  std::vector<IcDelta> out;
  const std::string named = s.String("file");
  if (named.empty()) return out;
  const auto resolved = ResolveInputPath(named, campaign_path);
  const char* kHeader = "header dh,du,dalpha_deg,dq_deg_s,dtheta_deg (or dw for dalpha_deg), "
                        "then one row of 5 numbers per initial condition";
  if (!resolved) {
    s.Problem("file", "initial-condition file not found", s.Given("file"), kHeader);
    return out;
  }
  std::ifstream in(*resolved);
  std::string line;
  std::getline(in, line);
  if (line == "dh,du,dw,dq_deg_s,dtheta_deg") {
    *third_is_w = true;
  } else if (line != "dh,du,dalpha_deg,dq_deg_s,dtheta_deg") {
    s.Problem("file", resolved->string() + ":1: unexpected header", "\"" + line + "\"", kHeader);
    return out;
  }
  constexpr double kDeg = std::numbers::pi / 180.0;
  for (int row = 2; std::getline(in, line); ++row) {
    if (line.empty()) continue;
    std::stringstream ss(line);
    IcDelta d{};
    std::string cell;
    int k = 0;
    bool ok = true;
    while (std::getline(ss, cell, ',')) {
      char* end = nullptr;
      const double v = std::strtod(cell.c_str(), &end);
      if (k >= kNumIcDims || end == cell.c_str() || *end != '\0' || !std::isfinite(v)) {
        ok = false;
        break;
      }
      d[k++] = v;
    }
    if (!ok || k != kNumIcDims) {
      s.Problem("file", resolved->string() + ":" + std::to_string(row) + ": bad row",
                "\"" + line + "\"", kHeader);
      return {};
    }
    if (!*third_is_w) d[2] *= kDeg;
    d[3] *= kDeg;
    d[4] *= kDeg;
    out.push_back(d);
  }
  if (out.empty()) s.Problem("file", "no initial conditions in the file", s.Given("file"), kHeader);
  return out;
}

double Draw(const Perturbation& p, Rng* rng) {
  switch (p.kind) {
    case Perturbation::Kind::kNone: return 0.0;
    case Perturbation::Kind::kFixed: return p.value;
    case Perturbation::Kind::kUniform: return rng->Uniform(p.min, p.max);
    case Perturbation::Kind::kNormal: return p.mean + p.sigma * rng->Normal();
    case Perturbation::Kind::kTruncatedNormal:
      // Rejection: deterministic given the stream; bounded tries fall back to clamping.
      for (int k = 0; k < 1000; ++k) {
        const double v = p.mean + p.sigma * rng->Normal();
        if (v >= p.min && v <= p.max) return v;
      }
      return std::clamp(p.mean, p.min, p.max);
  }
  return 0.0;
}

}  // namespace

std::uint64_t Fnv1a64(std::string_view text) {
  std::uint64_t h = 0xcbf29ce484222325ull;
  for (const char ch : text) {
    h ^= static_cast<unsigned char>(ch);
    h *= 0x100000001b3ull;
  }
  return h;
}

std::int64_t Campaign::RunsOfVariant(int v) const {
  const CampaignVariant& cv = variants[v];
  std::int64_t runs = 0;
  if (__builtin_mul_overflow(static_cast<std::int64_t>(cv.kappas.size()),
                             static_cast<std::int64_t>(cv.steps.size()), &runs) ||
      __builtin_mul_overflow(runs, static_cast<std::int64_t>(initial_conditions.count), &runs)) {
    throw std::overflow_error("variant " + cv.scenario.name + ": " +
                              std::to_string(cv.kappas.size()) + " kappa x " +
                              std::to_string(cv.steps.size()) + " N x " +
                              std::to_string(initial_conditions.count) +
                              " initial conditions is more runs than an int64 holds");
  }
  return runs;
}

namespace {

namespace fs = std::filesystem;

// Aircraft files, loaded once each; their own problems are reported with their own file.
class AircraftCache {
 public:
  explicit AircraftCache(const fs::path& campaign_path) : campaign_path_(campaign_path) {}

  void Load(TomlSection section, FlightSpec* sc) {
    const std::string named = section.String("aircraft");
    if (named.empty()) return;
    const auto resolved = ResolveInputPath(named, campaign_path_);
    if (!resolved) {
      section.Problem("aircraft", "aircraft file not found", section.Given("aircraft"),
                      "a path to an aircraft TOML file, absolute or relative to the working "
                      "directory or to this file's folder or one of its parents");
      return;
    }
    sc->aircraft_path = *resolved;
    auto it = cache_.find(*resolved);
    if (it == cache_.end()) {
      std::shared_ptr<const Aircraft> ac;
      try {
        ac = std::make_shared<const Aircraft>(LoadAircraft(*resolved));
      } catch (const InputError& e) {
        problems_.insert(problems_.end(), e.problems().begin(), e.problems().end());
      }
      it = cache_.emplace(*resolved, ac).first;
    }
    sc->aircraft = it->second;
  }

  std::vector<InputProblem>& problems() { return problems_; }

 private:
  fs::path campaign_path_;
  std::map<fs::path, std::shared_ptr<const Aircraft>> cache_;
  std::vector<InputProblem> problems_;
};

// The file-level sections every [[scenario]] table falls back to, key by key.
struct FileSections {
  TomlSection trim, simulation, icing, controller, reference, plant, analysis;
  // `controller = "an_ndi"` (a string, here or in a [[scenario]]) is shorthand for
  // `controller.type = "an_ndi"` with the other controller keys from the [controller] table.
  std::string controller_type;
};

FileSections ReadFileSections(TomlDocument* doc, TomlSection root) {
  const toml::node* top_controller = root.Local("controller");
  const bool shorthand = top_controller != nullptr && top_controller->is_string();
  return FileSections{
      .trim = root.Table("trim"),
      .simulation = root.Table("simulation"),
      .icing = root.Table("icing"),
      .controller = shorthand ? TomlSection(doc, nullptr, "controller", nullptr)
                              : root.Table("controller"),
      .reference = root.Table("reference"),
      .plant = root.Table("plant"),
      .analysis = root.Table("analysis"),
      .controller_type =
          shorthand ? root.String("controller", kControllers, "open_loop") : "open_loop",
  };
}

// The controller of one scenario table: its kind (`controller.type`, or the string shorthand)
// and the section its keys are read from. A top-level `controller = "..."` key could not
// coexist with the [controller] table in TOML (docs/campaign-format.md).
std::string ReadControllerKind(TomlSection st, const FileSections& f, TomlSection* ctl) {
  const toml::node* own = st.Local("controller");
  *ctl = f.controller;
  if (own != nullptr && own->is_string()) {
    return st.String("controller", kControllers, f.controller_type);
  }
  *ctl = st.Table("controller").WithFallback(f.controller);
  return ctl->String("type", kControllers, f.controller_type);
}

// The controller's own keys and its N values; the references of the closed loops.
void ReadControllerSection(const std::string& kind, TomlSection st, TomlSection ctl,
                           const FileSections& f, CampaignVariant* v,
                           std::vector<detail::DesignModelReading>* design_models) {
  FlightSpec& sc = v->scenario;
  v->steps = {1};  // open loop: no redesign; AN-NDI: sampled every step, N does not apply
  if (kind == "open_loop") {
    sc.controller = OpenLoopSpec{};
    return;
  }
  *design_models = detail::ReadDesignModels(ctl, kind == "an_ndi");
  if (kind == "ars_lqr") {
    ArsLqrSpec a;
    ReadController(ctl, &a, &sc.loop);
    v->steps = ReadSteps(ctl);
    a.design_model = design_models->front().spec;
    sc.controller = std::move(a);
  } else if (kind == "ltv_mpc") {
    // ARS-LQR's servo model and Λ keys, then the MPC's own.
    ArsLqrSpec a;
    ReadController(ctl, &a, &sc.loop);
    if (a.options.structure != ServoStructure::kFull) {
      ctl.Problem("structure", "ltv_mpc has the full structure only", ctl.Given("structure"),
                  "\"full\" (the sequential loops' virtual inputs have no limits to plan in)");
    }
    if (sc.loop.update != ControlUpdate::kContinuous) {
      ctl.Problem("control_update", "not an ltv_mpc key", ctl.Given("control_update"),
                  "nothing: the MPC holds its move over the sample (sample_s)");
    }
    LtvMpcSpec m;
    m.design = a.options;
    m.weights_preset = a.weights_preset;
    ReadLtvMpc(ctl, &m.options);
    v->steps = ReadSteps(ctl);
    m.design_model = design_models->front().spec;
    const double dt = sc.loop.simulation.dt_s;
    const double ratio = m.options.sample_s / dt;
    if (m.options.sample_s > 0.0 &&
        (std::lround(ratio) < 1 || std::abs(ratio - std::lround(ratio)) > 1e-9 * ratio)) {
      ctl.Problem("sample_s", "not a whole number of simulation steps", ctl.Given("sample_s"),
                  "0 (the simulation step) or a multiple >= 1 of simulation.dt");
    }
    sc.controller = std::move(m);
  } else {
    AnNdiSpec a;
    ReadAnNdi(ctl.Table("an_ndi"), &a);
    a.nominal_aero = design_models->front().spec.aero;
    sc.controller = std::move(a);
  }
  TomlSection ref = st.Table("reference").WithFallback(f.reference);
  sc.loop.h_ref_m =
      ref.Number("h_ref", NumberRule::Closed(0.0, kIsaTropopause, "m"), sc.trim.altitude_m);
  sc.loop.u_ref_mps = ref.Number("u_ref", NumberRule::Closed(1.0, 300.0, "m/s"), 57.25);
}

// Closed-loop integration keys of [simulation] (read for every scenario; open_loop ignores
// them).
void ReadLoopIntegration(TomlSection sim, ClosedLoopOptions* loop) {
  loop->rk4_max_eig_step =
      sim.Number("rk4_max_eig_step", NumberRule::Closed(0.0, 2.5), loop->rk4_max_eig_step);
  loop->max_substeps = static_cast<int>(sim.Integer("max_substeps", 1, 1000, loop->max_substeps));
  loop->saturation_limit_s =
      sim.Number("saturation_limit_s", NumberRule::Positive("s"), loop->saturation_limit_s);
  loop->coupled_spectrum = sim.Bool("coupled_spectrum", loop->coupled_spectrum);
}

// One scenario: a [[scenario]] table over the file-level sections (or, without such tables,
// the file itself); one variant per reading of its design model.
std::vector<CampaignVariant> ReadVariant(TomlSection st, TomlSection root, const FileSections& f,
                                         bool single, const Campaign& c,
                                         std::set<std::string>* names, AircraftCache* aircraft) {
  static const std::regex kNamePattern("[A-Za-z0-9][A-Za-z0-9_.-]*");
  TomlSection s = st.WithFallback(root);
  CampaignVariant v;
  FlightSpec& sc = v.scenario;
  sc.name = single ? c.name : st.String("name");
  if (!single && !sc.name.empty() && !std::regex_match(sc.name, kNamePattern)) {
    st.Problem("name", "not usable as a folder name", st.Given("name"),
               "letters, digits, '_', '.', '-', starting with a letter or digit");
  } else if (!single && !sc.name.empty() && !names->insert(sc.name).second) {
    st.Problem("name", "duplicate scenario name", st.Given("name"), "a name unique in the file");
  }
  TomlSection ctl = f.controller;
  const std::string kind = ReadControllerKind(st, f, &ctl);
  aircraft->Load(s, &sc);
  sc.trim = ReadTrim(st.Table("trim").WithFallback(f.trim));
  TomlSection sim = st.Table("simulation").WithFallback(f.simulation);
  sc.loop.simulation = ReadSimulation(sim);
  TomlSection ice = st.Table("icing").WithFallback(f.icing);
  sc.icing = ReadIcing(ice);
  v.kappas = ReadKappa(ice, c.seed, sc.icing.allow_extrapolation);
  if (!v.kappas.empty()) sc.icing.kappa = v.kappas.front();
  std::vector<detail::DesignModelReading> design_models;
  ReadControllerSection(kind, st, ctl, f, &v, &design_models);
  if (!v.steps.empty()) sc.loop.steps = v.steps.front();
  ReadLoopIntegration(sim, &sc.loop);
  // [analysis]: what is computed beside the flight. Margins: ARS-LQR's frozen-time designs and
  // AN-NDI's sampled loop at every sample (docs/margins.md, docs/controller.md).
  TomlSection analysis = st.Table("analysis").WithFallback(f.analysis);
  sc.loop.margins = analysis.Bool("margins", false) && (kind == "ars_lqr" || kind == "an_ndi");
  // The time-varying closed loop along the run (docs/ltv.md): ARS-LQR's; the window keys are
  // read (and checked) whatever the controller.
  sc.loop.ltv = analysis.Bool("ltv", false) && kind == "ars_lqr";
  // The optimal-cost bound of every closed-loop run (docs/controller.md, "Optimal-cost bound").
  sc.loop.optimal_bound = analysis.Bool("optimal_bound", false) && kind != "open_loop";
  sc.loop.ltv_options.window_s =
      analysis.Number("ltv_window_s", NumberRule::Positive("s"), sc.loop.ltv_options.window_s);
  sc.loop.ltv_options.window_stride_s = analysis.Number(
      "ltv_window_stride_s", NumberRule::Positive("s"), sc.loop.ltv_options.window_stride_s);
  TomlSection plant = st.Table("plant").WithFallback(f.plant);
  sc.plant = detail::ReadPlant(plant);
  v.dispersions = detail::ReadDispersions(plant.Table("dispersions"));
  if (kind == "open_loop" && (sc.plant.actuators.any() || sc.plant.sensors.any() ||
                              sc.plant.turbulence.enabled)) {
    plant.Problem("actuators", "the open loop has no actuators, sensors or gust model",
                  "[plant.actuators], [plant.sensors] or [plant.turbulence]",
                  "a closed-loop controller (ars_lqr or an_ndi); the open loop flies "
                  "[plant.dispersions] only");
  }
  for (const detail::DesignModelReading& r : design_models) {
    if (r.spec.actuators && !sc.plant.actuators.any()) {
      ctl.Problem("design_model", "actuators = true, but the plant has no actuators to model",
                  ctl.Given("design_model"),
                  "[plant.actuators] with a lag (elevator_tau_s or throttle_tau_s > 0)");
    }
  }
  if (design_models.size() <= 1) return {v};
  // Design-model readings expand into variants, like kappa values expand into runs: the same
  // initial conditions and plant draws in each (paired).
  std::vector<CampaignVariant> out;
  for (const detail::DesignModelReading& r : design_models) {
    CampaignVariant e = v;
    e.scenario.name = sc.name + "." + r.label;
    if (!names->insert(e.scenario.name).second) {
      st.Problem("name", "duplicate variant name", e.scenario.name, "names unique in the file");
    }
    if (auto* a = std::get_if<ArsLqrSpec>(&e.scenario.controller)) a->design_model = r.spec;
    if (auto* a = std::get_if<AnNdiSpec>(&e.scenario.controller)) a->nominal_aero = r.spec.aero;
    if (auto* m = std::get_if<LtvMpcSpec>(&e.scenario.controller)) m->design_model = r.spec;
    out.push_back(std::move(e));
  }
  return out;
}

// Explicit initial conditions: [[dh, du, dalpha_deg, dq_deg_s, dtheta_deg], ...].
std::vector<IcDelta> ReadIcList(TomlSection ics, const toml::node* list) {
  const char* kAllowed = "a non-empty list of [dh (m), du (m/s), dalpha_deg, dq_deg_s, "
                         "dtheta_deg] lists of 5 numbers";
  std::vector<IcDelta> out;
  const toml::array* rows = list->as_array();
  if (rows == nullptr || rows->empty()) {
    ics.ProblemAt(list, "list", rows == nullptr ? "wrong type" : "empty list",
                  TomlSection::Text(*list), kAllowed);
    return out;
  }
  for (const toml::node& row : *rows) {
    const toml::array* r = row.as_array();
    IcDelta d{};
    bool ok = r != nullptr && r->size() == kNumIcDims;
    for (int k = 0; ok && k < kNumIcDims; ++k) {
      const toml::node* x = r->get(static_cast<std::size_t>(k));
      if (const auto* i = x->as_integer()) {
        d[k] = static_cast<double>(i->get());
      } else if (const auto* fp = x->as_floating_point(); fp && std::isfinite(fp->get())) {
        d[k] = fp->get();
      } else {
        ok = false;
      }
    }
    if (!ok) {
      ics.ProblemAt(&row, "list", "bad initial condition", TomlSection::Text(row), kAllowed);
      continue;
    }
    d[2] *= kDeg;
    d[3] *= kDeg;
    d[4] *= kDeg;
    out.push_back(d);
  }
  return out;
}

// Drawn initial conditions: count and one distribution per dimension.
void ReadIcDistributions(TomlSection ics, InitialConditionSpec* spec) {
  spec->count = static_cast<int>(ics.Integer("count", 1, 10000000, 1));
  spec->dims[0] = ReadPerturbation(ics, "h", 1.0, "m");
  spec->dims[1] = ReadPerturbation(ics, "u", 1.0, "m/s");
  if (ics.Has("w")) {
    spec->third_is_w = true;
    spec->dims[2] = ReadPerturbation(ics, "w", 1.0, "m/s");
    if (ics.Has("alpha_deg")) {
      ics.Problem("alpha_deg", "alpha_deg and w are exclusive", ics.Given("alpha_deg"),
                  "perturb either w (m/s) or alpha_deg");
    }
  } else {
    spec->dims[2] = ReadPerturbation(ics, "alpha_deg", kDeg, "deg");
  }
  spec->dims[3] = ReadPerturbation(ics, "q_deg_s", kDeg, "deg/s");
  spec->dims[4] = ReadPerturbation(ics, "theta_deg", kDeg, "deg");
}

// [initial_conditions]: an explicit list, a CSV file, or a count with distributions.
InitialConditionSpec ReadInitialConditions(TomlSection ics, const fs::path& campaign_path) {
  InitialConditionSpec spec;
  ics.Raw("file");  // known keys even when absent, for the unknown-key suggestions
  ics.Raw("w");
  if (const toml::node* list = ics.Raw("list")) {
    spec.explicit_list = ReadIcList(ics, list);
    spec.count = static_cast<int>(std::max<std::size_t>(1, spec.explicit_list.size()));
    for (const char* k : {"count", "file", "h", "u", "w", "alpha_deg", "q_deg_s", "theta_deg"}) {
      if (ics.Has(k)) {
        ics.Problem(k, "exclusive with list", ics.Given(k),
                    "either list, or file, or count with perturbations");
      }
    }
  } else if (ics.Has("file")) {
    spec.explicit_list = ReadIcCsv(ics, campaign_path, &spec.third_is_w);
    spec.count = static_cast<int>(std::max<std::size_t>(1, spec.explicit_list.size()));
    if (ics.Has("count")) {
      ics.Problem("count", "count and file are exclusive", ics.Given("count"),
                  "the file's rows give the count");
    }
  } else {
    ReadIcDistributions(ics, &spec);
  }
  return spec;
}

// [record]
RecordSpec ReadRecord(TomlSection rec) {
  RecordSpec r;
  const std::string frozen = rec.String("frozen", {"all", "abscissa", "none"}, "all");
  r.frozen = frozen == "none"       ? FrozenRecording::kNone
             : frozen == "abscissa" ? FrozenRecording::kAbscissa
                                    : FrozenRecording::kAll;
  const std::string ts = rec.String("timeseries", {"none", "first", "first_ics", "all"}, "none");
  if (ts == "all") {
    r.timeseries_runs = -1;
  } else if (ts == "first") {
    r.timeseries_runs = rec.Integer("timeseries_count", 1, 100000000, 10);
  } else if (ts == "first_ics") {
    // Every run (each variant and κ) of the first `timeseries_count` initial conditions:
    // paired runs of different controllers for the comparison overlays.
    r.timeseries_ics = rec.Integer("timeseries_count", 1, 100000000, 1);
  } else if (rec.Has("timeseries_count")) {
    rec.Problem("timeseries_count", "only with timeseries = \"first\" or \"first_ics\"",
                rec.Given("timeseries_count"), "timeseries = \"first\" or \"first_ics\"");
  }
  return r;
}

// Throws every problem of the file (unknown keys included) and of its aircraft files.
void FinishDocument(TomlDocument* doc, std::vector<InputProblem> aircraft_problems) {
  try {
    doc->Finish();
  } catch (const InputError& e) {
    std::vector<InputProblem> all = e.problems();
    all.insert(all.end(), aircraft_problems.begin(), aircraft_problems.end());
    throw InputError(std::move(all));
  }
  if (!aircraft_problems.empty()) throw InputError(std::move(aircraft_problems));
}

// Why `name` cannot be one folder name (a path component under another folder), or "" when
// it can: not empty, not "." or "..", no separator ('/', and '\\' for the other systems), no
// control character (NUL, newline, ...).
std::string NotOneFolderName(std::string_view name) {
  if (name.empty()) return "empty";
  if (name == "." || name == "..") return "'" + std::string(name) + "' is not a folder of its own";
  for (const char ch : name) {
    const auto u = static_cast<unsigned char>(ch);
    if (ch == '/' || ch == '\\') return "it contains a path separator";
    if (u < 0x20 || u == 0x7f) return "it contains a control character";
  }
  return "";
}

// κ values × N values × initial conditions over the variants, at most kMaxRunCount: counted
// without overflow (in unsigned 64 bits, saturating), the problem recorded at
// initial_conditions.count with each variant's factors.
void CheckRunCount(const Campaign& c, TomlSection ics) {
  constexpr std::uint64_t kSaturated = std::numeric_limits<std::uint64_t>::max();
  std::uint64_t total = 0;
  double approx = 0.0;  // the count when it does not fit
  std::string factors;
  for (std::size_t v = 0; v < c.variants.size(); ++v) {
    const CampaignVariant& cv = c.variants[v];
    const std::uint64_t n = static_cast<std::uint64_t>(c.initial_conditions.count);
    std::uint64_t runs = 0;
    if (__builtin_mul_overflow(static_cast<std::uint64_t>(cv.kappas.size()),
                               static_cast<std::uint64_t>(cv.steps.size()), &runs) ||
        __builtin_mul_overflow(runs, n, &runs) || __builtin_add_overflow(total, runs, &total)) {
      total = kSaturated;
    }
    approx += static_cast<double>(cv.kappas.size()) * static_cast<double>(cv.steps.size()) *
              static_cast<double>(n);
    if (v < 3) {
      factors += (v ? " + " : "") + cv.scenario.name + ": " + std::to_string(cv.kappas.size()) +
                 " kappa x " + std::to_string(cv.steps.size()) + " N x " + std::to_string(n) +
                 " initial conditions";
    } else if (v == 3) {
      factors += " + " + std::to_string(c.variants.size() - 3) + " more variants";
    }
  }
  if (total <= static_cast<std::uint64_t>(kMaxRunCount)) return;
  char count[64];
  if (total == kSaturated) {
    std::snprintf(count, sizeof count, "about %.3g", approx);
  } else {
    std::snprintf(count, sizeof count, "%llu", static_cast<unsigned long long>(total));
  }
  ics.Problem("count",
              "the campaign expands to " + std::string(count) + " runs (" + factors + ")",
              ics.Given("count"),
              "at most " + std::to_string(kMaxRunCount) + " runs in all (the sum over variants "
              "of kappa values x steps values x initial conditions; docs/campaign-format.md, "
              "\"Run count\")");
}

// The campaign's own keys: name (default: the file's stem), description, seed, output folder.
void ReadCampaignKeys(TomlSection root, Campaign* c) {
  c->name = root.String("name", {}, c->path.stem().string());
  // The name is a folder: the default store results/<name>, and a scenario file's one scenario
  // DIR/<name> (issue 18: "../../x" or an absolute path wrote outside DIR).
  if (const std::string why = NotOneFolderName(c->name); !why.empty() && root.Local("name") != nullptr &&
                                                  root.Local("name")->is_string()) {
    root.Problem("name", "not usable as a folder name: " + why, root.Given("name"),
                 "one folder name: not empty, not '.' or '..', without '/', '\\' or control "
                 "characters");
  }
  c->description = root.String("description", {}, "");
  c->seed = static_cast<std::uint64_t>(root.Integer("seed", 0, INT64_MAX, 1));
  c->output = root.String("output", {}, (fs::path("results") / c->name).string());
}

}  // namespace

Campaign LoadCampaign(const std::filesystem::path& path) {
  TomlDocument doc(path);
  Campaign c;
  c.path = path;
  c.text = ReadFile(path);  // TomlDocument has read it already: this cannot fail but for a race
  c.hash = Fnv1a64(c.text);
  TomlSection root = doc.Root();
  ReadCampaignKeys(root, &c);

  AircraftCache aircraft(path);
  const FileSections sections = ReadFileSections(&doc, root);
  std::vector<TomlSection> tables = root.TableArray("scenario", false);
  // Without [[scenario]] tables, the file-level sections describe the one variant.
  const bool single = tables.empty();
  if (single) tables.emplace_back(&doc, nullptr, "scenario", nullptr);
  std::set<std::string> names;
  for (TomlSection& st : tables) {
    for (CampaignVariant& v : ReadVariant(st, root, sections, single, c, &names, &aircraft)) {
      c.variants.push_back(std::move(v));
    }
  }
  c.initial_conditions = ReadInitialConditions(root.Table("initial_conditions"), path);
  c.record = ReadRecord(root.Table("record"));
  // [report] require_ltv_certificate: read by the report from the store's campaign.toml
  // (docs/report.md, "Frozen time against time-varying"); checked here with the rest of the file.
  root.Table("report").Bool("require_ltv_certificate", false);
  CheckRunCount(c, root.Table("initial_conditions"));
  FinishDocument(&doc, std::move(aircraft.problems()));

  std::int64_t offset = 0;
  for (int v = 0; v < static_cast<int>(c.variants.size()); ++v) {
    c.variant_offsets.push_back(offset);
    offset += c.RunsOfVariant(v);
  }
  c.run_count = offset;
  return c;
}

RunSpec DescribeRun(const Campaign& c, std::int64_t id) {
  RunSpec r;
  r.id = id;
  int v = static_cast<int>(c.variants.size()) - 1;
  while (v > 0 && c.variant_offsets[v] > id) --v;
  r.variant = v;
  const CampaignVariant& cv = c.variants[v];
  std::int64_t local = id - c.variant_offsets[v];
  const int n_ic = c.initial_conditions.count;
  const int n_steps = static_cast<int>(cv.steps.size());
  // Order: κ (slowest), then N, then IC (fastest): the runs of one (κ, N) group are contiguous.
  r.ic_index = static_cast<int>(local % n_ic);
  local /= n_ic;
  r.steps_index = static_cast<int>(local % n_steps);
  r.kappa_index = static_cast<int>(local / n_steps);
  r.kappa = cv.kappas[r.kappa_index];
  r.steps = cv.steps[r.steps_index];
  r.delta = DrawInitialCondition(c, r.ic_index);
  return r;
}

IcDelta DrawInitialCondition(const Campaign& c, int ic) {
  const InitialConditionSpec& s = c.initial_conditions;
  if (!s.explicit_list.empty()) return s.explicit_list[ic];
  IcDelta d{};
  for (int k = 0; k < kNumIcDims; ++k) {
    Rng rng = Rng::Stream(c.seed, static_cast<std::uint64_t>(ic), static_cast<std::uint64_t>(k));
    d[k] = Draw(s.dims[k], &rng);
  }
  return d;
}

FlightSpec FlightForRun(const Campaign& c, const RunSpec& run) {
  FlightSpec s = c.variants[run.variant].scenario;
  s.icing.kappa = run.kappa;
  s.loop.steps = run.steps;
  s.initial = InitialOffset{run.delta, c.initial_conditions.third_is_w};
  ApplyPlantDraws(c, run.variant, run.ic_index, &s);
  return s;
}

void ApplyPlantDraws(const Campaign& c, int variant, int ic, FlightSpec* flight) {
  flight->plant.dispersion = DrawDispersion(c.variants[variant].dispersions, c.seed, ic);
  flight->plant.noise_seed = NoiseSeed(c.seed, ic);
}

}  // namespace icestab
