// SPDX-License-Identifier: GPL-3.0-or-later
#pragma once
/// @file Time-varying icing of the aerodynamic coefficients (paper §2.3, Eqs. 20–21, Table 6).
/// IcingModel is immutable after construction; At() does not allocate and is thread-safe.

#include <optional>
#include <string>
#include <string_view>

#include "icestab/model/aircraft.hpp"

namespace icestab {

/// Where the ice is. kWingAndTail uses the paper's Table 6 (κ = 1 row); kWing and kTail use the
/// UIUC factors ΔC = η_ref·k′ (Fig. 9's wing-only and tail-only cases); kWingAndTailUiuc uses
/// the UIUC all-ice factors the same way (Table 6 was made from them, with small differences:
/// docs/model.md).
enum class IcingConfiguration { kNone, kWing, kTail, kWingAndTail, kWingAndTailUiuc };

/// How a coefficient moves from clean to iced as the ice fraction s(t) goes 0 → 1.
enum class IcingLaw {
  /// C(t) = C_clean·(1 + κ·s(t)·ΔC) — Bragg's Eq. 20 with η = κ·η_ref·s(t). Default: it is the
  /// law that reproduces Table 6's κ = 3 row (3× the κ = 1 percentages).
  kScaled,
  /// C(t) = C_clean + (κ·C_ice − C_clean)·s(t), C_ice = C_clean·(1 + ΔC) — the paper's Eq. 21
  /// read literally. At κ = 3 it triples every coefficient, not Table 6's κ = 3 row.
  kLiteral,
};

std::string_view ToString(IcingConfiguration c);
std::string_view ToString(IcingLaw law);
std::optional<IcingConfiguration> ParseIcingConfiguration(std::string_view s);
std::optional<IcingLaw> ParseIcingLaw(std::string_view s);

/// The icing of one run. s(t) = clamp((t − t1)/Δt, 0, 1); Δt = 0 is a step at t1.
struct IcingSchedule {
  IcingConfiguration configuration = IcingConfiguration::kWingAndTail;
  IcingLaw law = IcingLaw::kScaled;
  double kappa = 1.0;                ///< severity κ; the paper's range is [1, 3]
  double start_s = 1.0;              ///< t1: ice starts growing (paper: 1 s)
  double duration_s = 99.0;          ///< Δt: growth period (paper: from 1 s to 100 s)
  bool allow_extrapolation = false;  ///< permit κ outside [1, 3]

  /// Empty when valid, else what is wrong (κ outside [1, 3] without extrapolation, negative
  /// Δt, non-finite values).
  std::string Validate() const;
};

/// Icing applied to one aircraft.
class IcingModel {
 public:
  /// Throws std::invalid_argument when schedule.Validate() is not empty.
  IcingModel(const Aircraft& aircraft, const IcingSchedule& schedule);

  /// Ice fraction s(t) ∈ [0, 1].
  double Fraction(double t_s) const;
  /// Coefficients at time t. No allocation.
  AeroCoefficients At(double t_s) const { return AtFraction(Fraction(t_s)); }
  /// Coefficients at ice fraction s.
  AeroCoefficients AtFraction(double s) const;
  /// Signed fractional change per unit κ·s of each coefficient (ΔC).
  const AeroCoefficients& delta() const { return delta_; }
  const AeroCoefficients& clean() const { return clean_; }
  const IcingSchedule& schedule() const { return schedule_; }

 private:
  AeroCoefficients clean_;
  AeroCoefficients delta_;
  IcingSchedule schedule_;
};

}  // namespace icestab
