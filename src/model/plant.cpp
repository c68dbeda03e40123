// SPDX-License-Identifier: GPL-3.0-or-later
#include "icestab/model/plant.hpp"

#include <cmath>
#include <sstream>

#include "icestab/common/text.hpp"
#include "icestab/model/atmosphere.hpp"

namespace icestab {
namespace {

void Scale(const AeroCoefficients& factor, AeroCoefficients* c) {
  for (int i = 0; i < kNumAero; ++i) c->value[i] *= factor.value[i];
}

bool AllEqual(const AeroCoefficients& c, double v) {
  for (double x : c.value) {
    if (x != v) return false;
  }
  return true;
}

// SplitMix64's finalizer, for the derived seeds.
std::uint64_t Mix(std::uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

}  // namespace

AeroCoefficients PlantDispersion::Ones() {
  AeroCoefficients c;
  c.value.fill(1.0);
  return c;
}

bool PlantDispersion::identity() const {
  return AllEqual(aero_factor, 1.0) && mass_factor == 1.0 && iyy_factor == 1.0 &&
         AllEqual(ice_delta_factor, 1.0) && ice_onset_shift_s == 0.0 &&
         ice_duration_factor == 1.0;
}

Aircraft DispersedAircraft(const Aircraft& nominal, const PlantDispersion& d) {
  Aircraft a = nominal;
  if (d.identity()) return a;
  Scale(d.aero_factor, &a.aero);
  a.mass_kg *= d.mass_factor;
  a.weight_N = a.mass_kg * kStandardGravity;
  a.iyy_kgm2 *= d.iyy_factor;
  // ΔC = η_ref·k′ for the UIUC configurations: scaling k′ scales their ΔC by the same factor.
  Scale(d.ice_delta_factor, &a.icing.table6_delta);
  Scale(d.ice_delta_factor, &a.icing.k_wing);
  Scale(d.ice_delta_factor, &a.icing.k_tail);
  Scale(d.ice_delta_factor, &a.icing.k_all);
  return a;
}

IcingSchedule DispersedSchedule(const IcingSchedule& nominal, const PlantDispersion& d) {
  IcingSchedule s = nominal;
  s.start_s += d.ice_onset_shift_s;
  s.duration_s *= d.ice_duration_factor;
  return s;
}

std::string ActuatorSpec::Validate() const {
  for (int j = 0; j < kNumControls; ++j) {
    const ActuatorChannel& c = channel(j);
    const char* name = j == kElevator ? "elevator" : "throttle";
    if (!(c.tau_s >= 0.0) || !std::isfinite(c.tau_s)) {
      return std::string(name) + " actuator: tau_s must be finite and >= 0";
    }
    if (!(c.rate_limit > 0.0)) return std::string(name) + " actuator: rate limit must be > 0";
    if (!c.present() && std::isfinite(c.rate_limit)) {
      return std::string(name) + " actuator: a rate limit needs a lag tau_s > 0";
    }
  }
  return {};
}

bool SensorSpec::any() const {
  return !(sigma.isZero(0.0) && bias.isZero(0.0) && rate_sigma.isZero(0.0) &&
           rate_bias.isZero(0.0));
}

std::string SensorSpec::Validate() const {
  if (!sigma.allFinite() || !bias.allFinite() || !rate_sigma.allFinite() ||
      !rate_bias.allFinite()) {
    return "sensors: values must be finite";
  }
  if ((sigma.array() < 0.0).any() || (rate_sigma.array() < 0.0).any()) {
    return "sensors: sigma must be >= 0";
  }
  return {};
}

std::string TurbulenceSpec::Validate() const {
  if (!enabled) return {};
  if (!std::isfinite(sigma_mps) || sigma_mps < 0.0) return "turbulence: sigma must be >= 0";
  return {};
}

std::string PlantSpec::Validate() const {
  const PlantDispersion& d = dispersion;
  for (int i = 0; i < kNumAero; ++i) {
    if (!std::isfinite(d.aero_factor.value[i]) || !std::isfinite(d.ice_delta_factor.value[i])) {
      return "dispersion: factors must be finite";
    }
  }
  if (!(d.mass_factor > 0.0) || !(d.iyy_factor > 0.0) || !std::isfinite(d.mass_factor) ||
      !std::isfinite(d.iyy_factor)) {
    return "dispersion: mass and I_yy factors must be finite and > 0";
  }
  if (!std::isfinite(d.ice_onset_shift_s) || !(d.ice_duration_factor >= 0.0) ||
      !std::isfinite(d.ice_duration_factor)) {
    return "dispersion: ice onset shift must be finite, duration factor finite and >= 0";
  }
  if (std::string p = actuators.Validate(); !p.empty()) return p;
  if (std::string p = sensors.Validate(); !p.empty()) return p;
  return turbulence.Validate();
}

std::uint64_t TurbulenceSeed(std::uint64_t noise_seed) { return Mix(noise_seed ^ 0x7475726Bull); }
std::uint64_t SensorSeed(std::uint64_t noise_seed) { return Mix(noise_seed ^ 0x73656E73ull); }

std::string_view ToString(DesignIce i) {
  switch (i) {
    case DesignIce::kExact: return "exact";
    case DesignIce::kNone: return "none";
    case DesignIce::kEstimated: return "estimated";
  }
  return "?";
}

std::string_view ToString(DesignAero a) {
  return a == DesignAero::kNominal ? "nominal" : "plant";
}

std::optional<DesignIce> ParseDesignIce(std::string_view s) {
  constexpr DesignIce kAll[] = {DesignIce::kExact, DesignIce::kNone, DesignIce::kEstimated};
  return ParseByName(s, kAll);
}

std::optional<DesignAero> ParseDesignAero(std::string_view s) {
  constexpr DesignAero kAll[] = {DesignAero::kNominal, DesignAero::kPlant};
  return ParseByName(s, kAll);
}

std::string DesignModelSpec::Validate() const {
  if (!(kappa_factor > 0.0) || !std::isfinite(kappa_factor)) {
    return "design_model: kappa_factor must be finite and > 0";
  }
  if (!(delay_s >= 0.0) || !std::isfinite(delay_s)) {
    return "design_model: delay_s must be finite and >= 0";
  }
  if (!(actuator_rate_weight >= 0.0) || !std::isfinite(actuator_rate_weight)) {
    return "design_model: actuator_rate_weight must be finite and >= 0";
  }
  if (ice != DesignIce::kEstimated && (kappa_factor != 1.0 || delay_s != 0.0)) {
    return "design_model: kappa_factor and delay_s need ice = \"estimated\"";
  }
  return {};
}

namespace {
IcingSchedule DesignSchedule(const IcingSchedule& plant, const DesignModelSpec& spec) {
  IcingSchedule s = plant;
  if (spec.ice == DesignIce::kEstimated) {
    s.kappa = spec.kappa_factor * plant.kappa;
    s.allow_extrapolation = true;  // κ̂ may leave [1, 3] (a belief, not a flight condition)
  }
  return s;
}
}  // namespace

DesignModel::DesignModel(const Aircraft& aircraft, const IcingSchedule& plant_schedule,
                         const DesignModelSpec& spec)
    : aircraft_(aircraft), spec_(spec), icing_(aircraft, DesignSchedule(plant_schedule, spec)) {}

double DesignModel::Fraction(double t_s) const {
  switch (spec_.ice) {
    case DesignIce::kExact: return icing_.Fraction(t_s);
    case DesignIce::kNone: return 0.0;
    case DesignIce::kEstimated: return icing_.Fraction(t_s - spec_.delay_s);
  }
  return 0.0;
}

AeroCoefficients DesignModel::At(double t_s) const {
  switch (spec_.ice) {
    case DesignIce::kExact: return icing_.At(t_s);
    case DesignIce::kNone: return aircraft_.aero;
    case DesignIce::kEstimated: return icing_.At(t_s - spec_.delay_s);
  }
  return aircraft_.aero;
}

}  // namespace icestab
