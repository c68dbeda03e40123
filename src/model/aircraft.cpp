// SPDX-License-Identifier: GPL-3.0-or-later
#include "icestab/model/aircraft.hpp"

#include <cmath>
#include <numbers>

#include "icestab/common/toml_reader.hpp"
#include "icestab/model/atmosphere.hpp"

namespace icestab {
namespace {

// Physical sign of each clean coefficient, checked on load: a sign error is the commonest
// mistake in hand-copied aerodynamic data. 0 means "any sign".
// CX0 < 0 (drag), CZ_alpha < 0 (lift slope), Cm_alpha < 0 (static stability),
// Cm_q < 0 and CZ_q ≤ 0 (damping), Cm_de < 0 (positive δe = trailing edge down, nose down).
constexpr std::array<int, kNumAero> kAeroSign = {-1, 0, 0, 0, -1, -1, 0, 0, -1, -1, -1};

void ReadAero(TomlSection section, AeroCoefficients* out, bool check_signs) {
  for (int i = 0; i < kNumAero; ++i) {
    const std::string_view key = kAeroNames[i];
    NumberRule rule = NumberRule::Any(i == 2 ? "1/rad^2" : (i == 0 || i == 3 || i == 7) ? "-" : "1/rad");
    if (check_signs && kAeroSign[i] < 0) rule.max = 0.0, rule.max_exclusive = true;
    out->value[i] = section.Number(key, rule);
  }
}

}  // namespace

Aircraft LoadAircraft(const std::filesystem::path& path) {
  TomlDocument doc(path);
  TomlSection root = doc.Root();
  Aircraft ac;
  ac.source = path;
  ac.name = root.String("name");

  TomlSection geometry = root.Table("geometry", true);
  ac.wing_area_m2 = geometry.Number("wing_area_m2", NumberRule::Positive("m^2"));
  ac.wing_span_m = geometry.Number("wing_span_m", NumberRule::Positive("m"));
  ac.mean_chord_m = geometry.Number("mean_chord_m", NumberRule::Positive("m"));

  TomlSection mass = root.Table("mass", true);
  ac.weight_N = mass.Number("weight_N", NumberRule::Positive("N"));
  ac.mass_kg = ac.weight_N / kStandardGravity;
  ac.iyy_kgm2 = mass.Number("iyy_kgm2", NumberRule::Positive("kg m^2"));

  ReadAero(root.Table("aero", true), &ac.aero, /*check_signs=*/true);

  TomlSection propulsion = root.Table("propulsion", true);
  ac.engines = static_cast<int>(propulsion.Integer("engines", 1, 16));
  ac.max_thrust_per_engine_N =
      propulsion.Number("max_thrust_per_engine_N", NumberRule::Positive("N"));

  TomlSection limits = root.Table("limits", true);
  const NumberRule elevator = NumberRule::Closed(-std::numbers::pi / 2, std::numbers::pi / 2, "rad");
  ac.limits.elevator_min_rad = limits.Number("elevator_min_rad", elevator);
  ac.limits.elevator_max_rad = limits.Number("elevator_max_rad", elevator);
  ac.limits.throttle_min = limits.Number("throttle_min", NumberRule::Closed(0.0, 1.0));
  ac.limits.throttle_max = limits.Number("throttle_max", NumberRule::Closed(0.0, 1.0));
  if (!(ac.limits.elevator_min_rad < ac.limits.elevator_max_rad)) {
    limits.Problem("elevator_max_rad", "must exceed elevator_min_rad",
                   limits.Given("elevator_max_rad"),
                   "elevator_max_rad > elevator_min_rad = " + limits.Given("elevator_min_rad"));
  }
  if (!(ac.limits.throttle_min < ac.limits.throttle_max)) {
    limits.Problem("throttle_max", "must exceed throttle_min", limits.Given("throttle_max"),
                   "throttle_max > throttle_min = " + limits.Given("throttle_min"));
  }

  TomlSection icing = root.Table("icing", true);
  ac.icing.eta_ref = icing.Number("eta_ref", NumberRule::Positive());
  ReadAero(icing.Table("table6", true), &ac.icing.table6_delta, false);
  TomlSection k = icing.Table("uiuc_k", true);
  ReadAero(k.Table("wing", true), &ac.icing.k_wing, false);
  ReadAero(k.Table("tail", true), &ac.icing.k_tail, false);
  ReadAero(k.Table("all", true), &ac.icing.k_all, false);

  doc.Finish();
  return ac;
}

}  // namespace icestab
