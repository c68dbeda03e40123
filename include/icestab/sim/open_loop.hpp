// SPDX-License-Identifier: GPL-3.0-or-later
#pragma once
/// @file Open-loop simulation of the nonlinear aircraft with controls held (paper Fig. 9):
/// fixed-step RK4 over the five states plus the ground distance, icing evaluated at each RK4
/// stage time. The step does not allocate; a run allocates only its time-series buffer, once
/// (up to kMaxReservedRecords samples, sim/record_limits.hpp; a longer run grows it as it goes).

#include <numbers>
#include <string>
#include <string_view>
#include <vector>

#include "icestab/model/aircraft.hpp"
#include "icestab/model/dynamics.hpp"
#include "icestab/model/icing.hpp"

namespace icestab {

/// [h, w, q, θ, u, x_ground]: the model state plus the ground distance (m).
using FullState = Eigen::Matrix<double, kNumStates + 1, 1>;
inline constexpr int kGroundDistance = kNumStates;

struct SimulationOptions {
  double dt_s = 0.1;       ///< RK4 step (the paper's controller runs at 0.1 s)
  double t_end_s = 100.0;  ///< final time (paper: 100 s)
  /// A run ends `stalled` when |α| exceeds this (the linear aerodynamics end before stall;
  /// 15° is an engineering estimate, docs/model.md).
  double stall_alpha_rad = 15.0 * std::numbers::pi / 180.0;
  double min_airspeed_mps = 20.0;   ///< below: `diverged`
  double max_airspeed_mps = 150.0;  ///< above: `diverged`
  double min_altitude_m = 0.0;      ///< below (ground): `diverged`
  double max_altitude_m = 11000.0;  ///< above (ISA troposphere ends): `diverged`

  /// Empty when valid, else the problem.
  std::string Validate() const;
  /// Number of steps, round(t_end / dt).
  int steps() const;
};

/// How a run ended: the one status of every flight (open loop, ARS-LQR, AN-NDI, Fly()).
enum class FlightStatus {
  kOk,
  kDiverged,       ///< left the envelope (airspeed, altitude) or became non-finite
  kStalled,        ///< |α| beyond the stall angle
  kRiccatiFailed,  ///< ARS-LQR: a CARE failed
  kSaturated,      ///< a control held at its limit longer than the saturation limit
  kNdiSingular,    ///< AN-NDI: g(x) of Eq. 31 singular or a non-finite control
  kTrimFailed,     ///< Fly(): no level-flight trim at the requested point
  kBadInput,       ///< the options failed Validate() (the message says what); nothing simulated
  /// LTV-MPC: the run completed, but at least one QP (or redesign) failed and its fallback
  /// was applied (the message counts them; docs/controller.md, "LTV-MPC")
  kMpcFallback,
};
std::string_view ToString(FlightStatus s);

/// One row of a time series (SI units, radians): the CSV columns of docs/results-format.md.
struct TimeSample {
  double t, h, w, q, theta, u, alpha, V, delta_e, delta_t, x, ice;
};

/// Makes a time sample from a full state, controls and ice fraction.
TimeSample MakeSample(double t, const FullState& x, const ControlVector& u, double ice);

/// RK4 step of the full state with controls u held over [t, t + dt]. No allocation.
void StepHeldControls(const Aircraft& ac, const IcingModel& icing, double t, double dt,
                      const ControlVector& u, FullState* x);

/// Status check after a step: kOk, or why the run must stop (message in *why, not allocated
/// unless the run stops).
FlightStatus CheckEnvelope(const FullState& x, const SimulationOptions& options, std::string* why);

struct OpenLoopResult {
  FlightStatus status = FlightStatus::kOk;
  std::string message = "not run";
  std::vector<TimeSample> samples;  ///< t = 0, dt, …, up to t_end or the stop
};

/// Runs from x0 with controls u held for the whole run.
/// Options that fail Validate() end the run `bad_input`. Never throws for numerical trouble.
OpenLoopResult SimulateOpenLoop(const Aircraft& ac, const IcingModel& icing, const FullState& x0,
                                const ControlVector& u, const SimulationOptions& options);

}  // namespace icestab
