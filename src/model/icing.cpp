// SPDX-License-Identifier: GPL-3.0-or-later
#include "icestab/model/icing.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace icestab {

std::string_view ToString(IcingConfiguration c) {
  switch (c) {
    case IcingConfiguration::kNone: return "none";
    case IcingConfiguration::kWing: return "wing";
    case IcingConfiguration::kTail: return "tail";
    case IcingConfiguration::kWingAndTail: return "wing_and_tail";
    case IcingConfiguration::kWingAndTailUiuc: return "wing_and_tail_uiuc";
  }
  return "?";
}

std::string_view ToString(IcingLaw law) {
  return law == IcingLaw::kScaled ? "scaled" : "literal";
}

std::optional<IcingConfiguration> ParseIcingConfiguration(std::string_view s) {
  for (IcingConfiguration c :
       {IcingConfiguration::kNone, IcingConfiguration::kWing, IcingConfiguration::kTail,
        IcingConfiguration::kWingAndTail, IcingConfiguration::kWingAndTailUiuc}) {
    if (ToString(c) == s) return c;
  }
  return std::nullopt;
}

std::optional<IcingLaw> ParseIcingLaw(std::string_view s) {
  if (s == "scaled") return IcingLaw::kScaled;
  if (s == "literal") return IcingLaw::kLiteral;
  return std::nullopt;
}

std::string IcingSchedule::Validate() const {
  if (!std::isfinite(kappa)) return "kappa must be finite";
  if (!allow_extrapolation && (kappa < 1.0 || kappa > 3.0)) {
    return "kappa must lie in [1, 3] (the paper's range) unless allow_extrapolation = true";
  }
  if (kappa < 0.0) return "kappa must be >= 0";
  if (!std::isfinite(start_s)) return "start must be finite";
  if (!std::isfinite(duration_s) || duration_s < 0.0) return "duration must be >= 0";
  return {};
}

IcingModel::IcingModel(const Aircraft& aircraft, const IcingSchedule& schedule)
    : clean_(aircraft.aero), schedule_(schedule) {
  if (std::string problem = schedule.Validate(); !problem.empty()) {
    throw std::invalid_argument("IcingModel: " + problem);
  }
  const IcingData& d = aircraft.icing;
  auto from_k = [&](const AeroCoefficients& k) {
    AeroCoefficients delta;
    for (int i = 0; i < kNumAero; ++i) delta.value[i] = d.eta_ref * k.value[i];
    return delta;
  };
  switch (schedule.configuration) {
    case IcingConfiguration::kNone: delta_ = AeroCoefficients{}; break;
    case IcingConfiguration::kWing: delta_ = from_k(d.k_wing); break;
    case IcingConfiguration::kTail: delta_ = from_k(d.k_tail); break;
    case IcingConfiguration::kWingAndTail: delta_ = d.table6_delta; break;
    case IcingConfiguration::kWingAndTailUiuc: delta_ = from_k(d.k_all); break;
  }
}

double IcingModel::Fraction(double t_s) const {
  const double t1 = schedule_.start_s;
  if (schedule_.duration_s <= 0.0) return t_s >= t1 ? 1.0 : 0.0;
  return std::clamp((t_s - t1) / schedule_.duration_s, 0.0, 1.0);
}

AeroCoefficients IcingModel::AtFraction(double s) const {
  if (schedule_.configuration == IcingConfiguration::kNone) return clean_;
  AeroCoefficients c;
  const double kappa = schedule_.kappa;
  if (schedule_.law == IcingLaw::kScaled) {
    for (int i = 0; i < kNumAero; ++i) {
      c.value[i] = clean_.value[i] * (1.0 + kappa * s * delta_.value[i]);
    }
  } else {
    // Eq. 21: C_clean + (κ·C_ice − C_clean)·s with C_ice = C_clean·(1 + ΔC), applied to the
    // coefficients ice affects (ΔC ≠ 0); the others stay clean (docs/model.md, "Icing").
    for (int i = 0; i < kNumAero; ++i) {
      if (delta_.value[i] == 0.0) {
        c.value[i] = clean_.value[i];
        continue;
      }
      const double iced = clean_.value[i] * (1.0 + delta_.value[i]);
      c.value[i] = clean_.value[i] + (kappa * iced - clean_.value[i]) * s;
    }
  }
  return c;
}

}  // namespace icestab
