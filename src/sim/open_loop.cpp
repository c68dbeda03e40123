// SPDX-License-Identifier: GPL-3.0-or-later
#include "icestab/sim/open_loop.hpp"

#include <cmath>
#include <sstream>

#include "icestab/sim/record_limits.hpp"
#include "icestab/sim/rk4.hpp"
#include "loop_skeleton.hpp"

namespace icestab {

std::string SimulationOptions::Validate() const {
  if (!std::isfinite(dt_s) || dt_s <= 0.0) return "dt must be > 0 s";
  if (!std::isfinite(t_end_s) || t_end_s < dt_s) return "t_end must be >= dt";
  if (t_end_s / dt_s > 1e8) return "t_end / dt must not exceed 1e8 steps";
  if (!(stall_alpha_rad > 0.0)) return "stall angle must be > 0";
  if (!(min_airspeed_mps > 0.0 && min_airspeed_mps < max_airspeed_mps)) {
    return "airspeed bounds must satisfy 0 < min < max";
  }
  if (!(min_altitude_m < max_altitude_m)) return "altitude bounds must satisfy min < max";
  return {};
}

int SimulationOptions::steps() const { return static_cast<int>(std::lround(t_end_s / dt_s)); }

std::string_view ToString(FlightStatus s) {
  switch (s) {
    case FlightStatus::kOk: return "ok";
    case FlightStatus::kDiverged: return "diverged";
    case FlightStatus::kStalled: return "stalled";
    case FlightStatus::kRiccatiFailed: return "riccati_failed";
    case FlightStatus::kSaturated: return "saturated";
    case FlightStatus::kNdiSingular: return "ndi_singular";
    case FlightStatus::kTrimFailed: return "trim_failed";
    case FlightStatus::kBadInput: return "bad_input";
    case FlightStatus::kMpcFallback: return "mpc_fallback";
  }
  return "?";
}

TimeSample MakeSample(double t, const FullState& x, const ControlVector& u, double ice) {
  const StateVector s = x.head<kNumStates>();
  return TimeSample{t,         x[kH], x[kW],          x[kQ],         x[kTheta],           x[kU],
                    AngleOfAttack(s), Airspeed(s), u[kElevator], u[kThrottle], x[kGroundDistance],
                    ice};
}

void StepHeldControls(const Aircraft& ac, const IcingModel& icing, double t, double dt,
                      const ControlVector& u, FullState* x) {
  auto f = [&](double tau, const FullState& y) {
    FullState dy;
    const StateVector s = y.head<kNumStates>();
    dy.head<kNumStates>() = LongitudinalDerivative<double>(ac, icing.At(tau), s, u);
    dy[kGroundDistance] = GroundSpeed(s);
    return dy;
  };
  Rk4Step(f, t, dt, x);
}

FlightStatus CheckEnvelope(const FullState& x, const SimulationOptions& o, std::string* why) {
  // The message is built only when the run stops, so a passing check does not allocate.
  if (!x.allFinite()) {
    *why = "state became non-finite";
    return FlightStatus::kDiverged;
  }
  const StateVector s = x.head<kNumStates>();
  const double v = Airspeed(s);
  const double alpha = AngleOfAttack(s);
  const bool airspeed_bad = v < o.min_airspeed_mps || v > o.max_airspeed_mps;
  const bool altitude_bad = x[kH] < o.min_altitude_m || x[kH] > o.max_altitude_m;
  const bool stalled = std::abs(alpha) > o.stall_alpha_rad;
  if (!airspeed_bad && !altitude_bad && !stalled) return FlightStatus::kOk;
  std::ostringstream msg;
  msg.precision(5);
  if (airspeed_bad) {
    msg << "airspeed " << v << " m/s left [" << o.min_airspeed_mps << ", " << o.max_airspeed_mps
        << "] m/s";
  } else if (altitude_bad) {
    msg << "altitude " << x[kH] << " m left [" << o.min_altitude_m << ", " << o.max_altitude_m
        << "] m";
  } else {
    msg << "angle of attack " << alpha * 180.0 / std::numbers::pi
        << " deg beyond the stall angle " << o.stall_alpha_rad * 180.0 / std::numbers::pi
        << " deg";
  }
  *why = msg.str();
  return stalled && !airspeed_bad && !altitude_bad ? FlightStatus::kStalled : FlightStatus::kDiverged;
}

OpenLoopResult SimulateOpenLoop(const Aircraft& ac, const IcingModel& icing, const FullState& x0,
                                const ControlVector& u, const SimulationOptions& options) {
  OpenLoopResult result;
  if (std::string problem = options.Validate(); !problem.empty()) {
    result.status = FlightStatus::kBadInput;
    result.message = problem;
    return result;
  }
  const int n = options.steps();
  result.samples.reserve(ReservedRecords(static_cast<std::size_t>(n) + 1));  // issue 18
  FullState x = x0;
  result.samples.push_back(MakeSample(0.0, x, u, icing.Fraction(0.0)));
  for (int k = 0; k < n; ++k) {
    const double t = k * options.dt_s;
    StepHeldControls(ac, icing, t, options.dt_s, u, &x);
    const double t_next = (k + 1) * options.dt_s;
    std::string why;
    const FlightStatus status = CheckEnvelope(x, options, &why);
    if (status != FlightStatus::kOk) {
      result.status = status;
      result.message = detail::StopMessage(t_next, why);
      if (x.allFinite()) result.samples.push_back(MakeSample(t_next, x, u, icing.Fraction(t_next)));
      return result;
    }
    result.samples.push_back(MakeSample(t_next, x, u, icing.Fraction(t_next)));
  }
  result.status = FlightStatus::kOk;
  result.message = "completed " + std::to_string(n) + " steps";
  return result;
}

}  // namespace icestab
