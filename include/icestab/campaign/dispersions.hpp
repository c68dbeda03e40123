// SPDX-License-Identifier: GPL-3.0-or-later
#pragma once
/// @file Plant dispersions of a campaign (`[plant.dispersions]`, docs/plant.md): the laws each
/// dispersed quantity is drawn from, and the draw of one initial condition's plant. Each group
/// (aero, mass, iyy, ice_delta, ice_onset_s, ice_duration) has its own random stream seeded
/// from (campaign seed, IC index, group), so the same initial condition gets the same plant in
/// every variant, κ and N (paired), and switching one group on does not move another's draws.

#include <array>
#include <cstdint>
#include <string>

#include "icestab/model/plant.hpp"

namespace icestab {

/// One dispersed quantity's law: a normal with σ truncated at ±3σ (by rejection), or a
/// uniform of half-width w. Relative quantities draw δ and use the factor 1 + δ; the ice onset
/// draws a shift in seconds.
struct DispersionLaw {
  enum class Kind { kNone, kNormal, kUniform };
  Kind kind = Kind::kNone;
  double sigma = 0.0;       ///< kNormal
  double half_width = 0.0;  ///< kUniform
  bool any() const { return kind != Kind::kNone; }
};

/// The dispersion groups in stream order (their stream index is 1000 + group).
enum class DispersionGroup : int { kAero, kMass, kIyy, kIceDelta, kIceOnset, kIceDuration };
inline constexpr int kNumDispersionGroups = 6;
/// File keys of the groups, in DispersionGroup order.
inline constexpr std::array<const char*, kNumDispersionGroups> kDispersionKeys = {
    "aero", "mass", "iyy", "ice_delta", "ice_onset_s", "ice_duration"};

struct DispersionSpec {
  std::array<DispersionLaw, kNumDispersionGroups> laws{};
  const DispersionLaw& law(DispersionGroup g) const { return laws[static_cast<int>(g)]; }
  DispersionLaw& law(DispersionGroup g) { return laws[static_cast<int>(g)]; }
  bool any() const;
};

/// One draw of a law (δ, or the shift in s) from `rng`'s stream (see DrawDispersion).
/// Deterministic; a normal is redrawn until |δ| ≤ 3σ.
class Rng;
double DrawDispersionValue(const DispersionLaw& law, Rng* rng);

/// The plant of initial condition `ic`: every coefficient of `aero` and `ice_delta` drawn
/// independently (11 draws each, in Aero order), mass, I_yy, onset and duration one each.
/// The identity where a group has no law.
PlantDispersion DrawDispersion(const DispersionSpec& spec, std::uint64_t seed, int ic);

/// Names and values of a dispersion's drawn values, in runs.csv and summary.json order:
/// true_<coefficient>_factor (11, Aero order, e.g. true_CZ_alpha_factor), true_mass_factor,
/// true_iyy_factor, true_dC_<coefficient>_factor (11), true_ice_onset_shift_s,
/// true_ice_duration_factor. `visit(const char* name, double& or const double& value)`.
template <typename Dispersion, typename Visit>
void VisitDrawnValues(Dispersion& d, Visit&& visit) {
  static const std::array<std::string, kNumAero> kFactor = [] {
    std::array<std::string, kNumAero> n;
    for (int i = 0; i < kNumAero; ++i) n[i] = "true_" + std::string(kAeroNames[i]) + "_factor";
    return n;
  }();
  static const std::array<std::string, kNumAero> kDelta = [] {
    std::array<std::string, kNumAero> n;
    for (int i = 0; i < kNumAero; ++i) n[i] = "true_dC_" + std::string(kAeroNames[i]) + "_factor";
    return n;
  }();
  for (int i = 0; i < kNumAero; ++i) visit(kFactor[i].c_str(), d.aero_factor.value[i]);
  visit("true_mass_factor", d.mass_factor);
  visit("true_iyy_factor", d.iyy_factor);
  for (int i = 0; i < kNumAero; ++i) visit(kDelta[i].c_str(), d.ice_delta_factor.value[i]);
  visit("true_ice_onset_shift_s", d.ice_onset_shift_s);
  visit("true_ice_duration_factor", d.ice_duration_factor);
}

/// The noise seed (turbulence, sensors) of initial condition `ic`: paired across variants.
std::uint64_t NoiseSeed(std::uint64_t seed, int ic);

}  // namespace icestab
