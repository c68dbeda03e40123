// SPDX-License-Identifier: GPL-3.0-or-later
#pragma once
// The plant of one flight at run time (model/plant.hpp, docs/plant.md): the true aircraft and
// its icing, the gust and sensor errors of the current step (drawn once per step, held over it
// like the controls), and the actuators. Every closed loop integrates its field through this
// one object, so the truth enters each loop the same way. One per run; no allocation after
// construction. Private to src/sim.

#include <algorithm>
#include <cstdint>
#include <memory>

#include "icestab/common/random.hpp"
#include "icestab/model/dynamics.hpp"
#include "icestab/model/icing.hpp"
#include "icestab/model/plant.hpp"
#include "icestab/model/turbulence.hpp"

namespace icestab::detail {

class PlantRuntime {
 public:
  /// @param trim_altitude_m, trim_airspeed_mps set the Dryden scales; dt_s the noise sampling.
  /// @throws std::invalid_argument from the turbulence model on bad options.
  PlantRuntime(const Aircraft& ac, const IcingModel& icing, const PlantSpec& spec,
               double trim_altitude_m, double trim_airspeed_mps, double dt_s)
      : ac_(ac), icing_(icing), spec_(spec), sensor_rng_(SensorSeed(spec.noise_seed)) {
    if (spec.turbulence.enabled) {
      DrydenOptions o;
      o.intensity = spec.turbulence.intensity;
      o.sigma_mps = spec.turbulence.sigma_mps;
      o.altitude_m = std::max(trim_altitude_m, 0.0);
      o.airspeed_mps = trim_airspeed_mps;
      o.dt_s = dt_s;
      o.seed = TurbulenceSeed(spec.noise_seed);
      turbulence_ = std::make_unique<DrydenTurbulence>(o);
    }
    sensors_ = spec.sensors.any();
    DrawStep();
  }

  /// Draws the gust and the sensor errors of the next step (step 0's are drawn at
  /// construction): call once at the start of every step k ≥ 1.
  void NextStep() { DrawStep(); }

  /// ẋ of the plant at time t with the controls u the aircraft sees, in the held gust.
  StateVector Derivative(double t, const StateVector& x, const ControlVector& u) const {
    return LongitudinalDerivative<double>(ac_, icing_.At(t), x, u, gust_);
  }
  /// The plant's exact Jacobians at (x, u, t) in the held gust (icing and gust frozen).
  void Linearize(double t, const StateVector& x, const ControlVector& u, Linearization* out) const {
    icestab::Linearize(ac_, icing_.At(t), x, u, gust_, out);
  }

  bool has_actuators() const { return spec_.actuators.any(); }
  bool has_actuator(int j) const { return spec_.actuators.channel(j).present(); }
  const ActuatorChannel& actuator(int j) const { return spec_.actuators.channel(j); }
  double actuator_tau(int j) const { return spec_.actuators.channel(j).tau_s; }
  /// The rate of actuator j at position `pos` commanded to `cmd` (0 without an actuator).
  double ActuatorRate(int j, double cmd, double pos) const {
    const ActuatorChannel& c = spec_.actuators.channel(j);
    if (!c.present()) return 0.0;
    return std::clamp((cmd - pos) / c.tau_s, -c.rate_limit, c.rate_limit);
  }

  /// What the controller is fed: the state and its derivative with this step's errors.
  StateVector MeasuredState(const StateVector& x) const { return sensors_ ? x + state_error_ : x; }
  StateVector MeasuredRate(const StateVector& f) const { return sensors_ ? f + rate_error_ : f; }

  const Gust& gust() const { return gust_; }
  const IcingModel& icing() const { return icing_; }

 private:
  void DrawStep() {
    if (turbulence_) gust_ = turbulence_->Step();
    if (!sensors_) return;
    const SensorSpec& s = spec_.sensors;
    for (int i = 0; i < kNumStates; ++i) state_error_[i] = s.bias[i] + s.sigma[i] * sensor_rng_.Normal();
    for (int i = 0; i < kNumStates; ++i) {
      rate_error_[i] = s.rate_bias[i] + s.rate_sigma[i] * sensor_rng_.Normal();
    }
  }

  const Aircraft& ac_;
  const IcingModel& icing_;
  const PlantSpec& spec_;
  std::unique_ptr<DrydenTurbulence> turbulence_;
  Rng sensor_rng_;
  bool sensors_ = false;
  Gust gust_;
  StateVector state_error_ = StateVector::Zero();
  StateVector rate_error_ = StateVector::Zero();
};

}  // namespace icestab::detail
