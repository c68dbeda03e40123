// SPDX-License-Identifier: GPL-3.0-or-later
#pragma once
/// @file The plant and the design model kept apart (docs/plant.md). The **plant** is the
/// aircraft a flight really flies: the nominal aircraft with its dispersions applied, its
/// actuators, its sensors and the turbulence it meets. The **design model** is what an
/// ARS-LQR controller believes when it relinearizes: the nominal (or the plant's) aircraft and
/// an ice that is exact, absent or estimated. Every name, record and report keeps the two
/// apart: "believed" is the design model's, "true" the plant's. Plain data, no allocation in
/// the functions that run per step.

#include <array>
#include <cstdint>
#include <limits>
#include <optional>
#include <string>
#include <string_view>

#include "icestab/model/aircraft.hpp"
#include "icestab/model/dynamics.hpp"
#include "icestab/model/icing.hpp"
#include "icestab/model/turbulence.hpp"

namespace icestab {

// ---------------------------------------------------------------------------------------------
// The plant

/// The values one flight's dispersions drew (the identity by default: the nominal aircraft).
/// Factors multiply the nominal value; the onset shift adds to t1.
struct PlantDispersion {
  AeroCoefficients aero_factor = Ones();       ///< each clean coefficient
  double mass_factor = 1.0;                    ///< m
  double iyy_factor = 1.0;                     ///< I_y
  AeroCoefficients ice_delta_factor = Ones();  ///< each ΔC of the configuration (Table 6 row)
  double ice_onset_shift_s = 0.0;              ///< t1 += shift
  double ice_duration_factor = 1.0;            ///< Δt ·= factor

  bool identity() const;
  static AeroCoefficients Ones();
};

/// The nominal aircraft with a dispersion applied: coefficients, mass (and weight), I_y and the
/// icing factors (Table 6's ΔC and the UIUC k′, so every configuration sees the same factor).
Aircraft DispersedAircraft(const Aircraft& nominal, const PlantDispersion& d);
/// The icing schedule with the dispersion's onset shift and duration factor applied.
IcingSchedule DispersedSchedule(const IcingSchedule& nominal, const PlantDispersion& d);

/// One control channel's actuator: δ̇ = clamp((δ_cmd − δ)/τ, −rate_limit, rate_limit), the
/// position starting at the command; δ is what the aerodynamics and the engine see.
struct ActuatorChannel {
  double tau_s = 0.0;  ///< time constant (s); 0: no actuator (δ = δ_cmd)
  /// |δ̇| bound: rad/s for the elevator, 1/s for the throttle; ∞: none. Needs τ > 0.
  double rate_limit = std::numeric_limits<double>::infinity();
  bool present() const { return tau_s > 0.0; }
};

struct ActuatorSpec {
  ActuatorChannel elevator;
  ActuatorChannel throttle;
  const ActuatorChannel& channel(int j) const { return j == kElevator ? elevator : throttle; }
  bool any() const { return elevator.present() || throttle.present(); }
  std::string Validate() const;
};

/// Measurement errors of what the controller is fed: per state [h, w, q, θ, u] and per
/// component of the measured derivative ẋ. Each step draws white noise n ~ N(0, σ²), held over
/// the step like the controls; the bias is constant. SI units, radians.
struct SensorSpec {
  StateVector sigma = StateVector::Zero();
  StateVector bias = StateVector::Zero();
  StateVector rate_sigma = StateVector::Zero();
  StateVector rate_bias = StateVector::Zero();
  bool any() const;
  std::string Validate() const;
};

/// Dryden turbulence of the plant (model/turbulence.hpp). Altitude and airspeed that set the
/// scales are the flight's trim; the step is the simulation's.
struct TurbulenceSpec {
  bool enabled = false;
  TurbulenceIntensity intensity = TurbulenceIntensity::kModerate;
  double sigma_mps = 0.0;  ///< σ_w for TurbulenceIntensity::kGivenSigma
  std::string Validate() const;
};

/// Everything that makes the plant differ from the nominal aircraft (all off by default: the
/// plant is the nominal aircraft with the flight's icing).
struct PlantSpec {
  PlantDispersion dispersion;
  ActuatorSpec actuators;
  SensorSpec sensors;
  TurbulenceSpec turbulence;
  /// Seed of the turbulence and sensor noise (a campaign derives it from its seed and the
  /// initial condition, so variants stay paired).
  std::uint64_t noise_seed = 0;
  std::string Validate() const;
};

/// The seeds of a plant's two noise streams, derived from PlantSpec::noise_seed.
std::uint64_t TurbulenceSeed(std::uint64_t noise_seed);
std::uint64_t SensorSeed(std::uint64_t noise_seed);

// ---------------------------------------------------------------------------------------------
// The design model

/// What the design model knows of the ice.
enum class DesignIce {
  kExact,      ///< the plant's κ and ice fraction s(t) (today's behaviour)
  kNone,       ///< nothing: the clean aircraft at every redesign
  kEstimated,  ///< κ̂ = kappa_factor·κ and ŝ(t) = s(t − delay_s)
};
/// Which aircraft the design model's coefficients, mass and I_y are of.
enum class DesignAero {
  kNominal,  ///< the nominal aircraft (the plant's dispersions unknown)
  kPlant,    ///< the plant's dispersed aircraft
};
std::string_view ToString(DesignIce i);
std::string_view ToString(DesignAero a);
std::optional<DesignIce> ParseDesignIce(std::string_view s);
std::optional<DesignAero> ParseDesignAero(std::string_view s);

/// `[controller.design_model]` (docs/plant.md): what the controller believes the aircraft is.
struct DesignModelSpec {
  DesignIce ice = DesignIce::kExact;
  double kappa_factor = 1.0;  ///< kEstimated: κ̂ = factor·κ (> 0)
  double delay_s = 0.0;       ///< kEstimated: ŝ(t) = s(t − delay) (≥ 0)
  DesignAero aero = DesignAero::kNominal;
  /// Whether the design model includes the plant's actuators (their lags, as states of the loop
  /// plants they drive; needs plant actuators).
  bool actuators = false;
  /// With `actuators`: the Q weight of each actuator rate ȧ in the servo state (≥ 0).
  double actuator_rate_weight = 0.0;
  std::string Validate() const;
};

/// The design model of a flight at run time: which coefficients a redesign at time t uses.
/// Immutable, thread-safe, no allocation.
class DesignModel {
 public:
  /// @param aircraft the design aircraft (nominal or the plant's, by spec.aero)
  /// @param plant_schedule the plant's icing schedule (after dispersion)
  DesignModel(const Aircraft& aircraft, const IcingSchedule& plant_schedule,
              const DesignModelSpec& spec);
  /// The design model's coefficients at time t.
  AeroCoefficients At(double t_s) const;
  /// The design model's ice fraction at time t (ŝ(t); 0 for kNone).
  double Fraction(double t_s) const;
  const Aircraft& aircraft() const { return aircraft_; }
  const DesignModelSpec& spec() const { return spec_; }

 private:
  const Aircraft& aircraft_;
  DesignModelSpec spec_;
  IcingModel icing_;
};

}  // namespace icestab
