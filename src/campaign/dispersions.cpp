// SPDX-License-Identifier: GPL-3.0-or-later
#include "icestab/campaign/dispersions.hpp"

#include <cmath>

#include "icestab/common/random.hpp"

namespace icestab {

bool DispersionSpec::any() const {
  for (const DispersionLaw& l : laws) {
    if (l.any()) return true;
  }
  return false;
}

double DrawDispersionValue(const DispersionLaw& law, Rng* rng) {
  switch (law.kind) {
    case DispersionLaw::Kind::kNone: return 0.0;
    case DispersionLaw::Kind::kUniform: return rng->Uniform(-law.half_width, law.half_width);
    case DispersionLaw::Kind::kNormal:
      for (;;) {  // P(|z| > 3) = 0.27 %: a redraw is rare
        const double z = rng->Normal();
        if (std::abs(z) <= 3.0) return law.sigma * z;
      }
  }
  return 0.0;
}

PlantDispersion DrawDispersion(const DispersionSpec& spec, std::uint64_t seed, int ic) {
  PlantDispersion d;
  auto stream = [&](DispersionGroup g) {
    return Rng::Stream(seed, static_cast<std::uint64_t>(ic),
                       1000u + static_cast<std::uint64_t>(static_cast<int>(g)));
  };
  auto factor = [&](DispersionGroup g, double* out) {
    const DispersionLaw& law = spec.law(g);
    if (!law.any()) return;
    Rng rng = stream(g);
    *out = 1.0 + DrawDispersionValue(law, &rng);
  };
  auto factors = [&](DispersionGroup g, AeroCoefficients* out) {
    const DispersionLaw& law = spec.law(g);
    if (!law.any()) return;
    Rng rng = stream(g);
    for (double& v : out->value) v = 1.0 + DrawDispersionValue(law, &rng);
  };
  factors(DispersionGroup::kAero, &d.aero_factor);
  factor(DispersionGroup::kMass, &d.mass_factor);
  factor(DispersionGroup::kIyy, &d.iyy_factor);
  factors(DispersionGroup::kIceDelta, &d.ice_delta_factor);
  if (const DispersionLaw& law = spec.law(DispersionGroup::kIceOnset); law.any()) {
    Rng rng = stream(DispersionGroup::kIceOnset);
    d.ice_onset_shift_s = DrawDispersionValue(law, &rng);
  }
  factor(DispersionGroup::kIceDuration, &d.ice_duration_factor);
  return d;
}

std::uint64_t NoiseSeed(std::uint64_t seed, int ic) {
  return Rng::Stream(seed, static_cast<std::uint64_t>(ic), 2000u).Next();
}

}  // namespace icestab
