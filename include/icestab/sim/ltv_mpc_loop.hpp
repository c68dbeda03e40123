// SPDX-License-Identifier: GPL-3.0-or-later
#pragma once
/// @file Closing the LTV-MPC loop on the nonlinear aircraft (docs/controller.md, "LTV-MPC"):
/// every N simulation steps the design model is linearized at the measured state, the
/// commanded controls and t, and the MPC model is rebuilt (Van Loan, DARE, the QP's
/// matrices); at every MPC sample the QP is solved for the measured augmented state and the
/// commanded controls, and its first move μ is held over the sample: the commanded controls
/// ramp at μ inside the RK4 stages (the plant's actuators, gusts and sensors enter as for
/// ARS-LQR). The run records what an ARS-LQR run records (no frozen-time designs) and the QP's
/// statuses and iterations. A QP that fails is counted, its move replaced by the fallback, and
/// a run that would have ended `ok` ends `mpc_fallback`. A run never throws for numerical
/// trouble.

#include <string>

#include "icestab/control/ltv_mpc.hpp"
#include "icestab/model/plant.hpp"
#include "icestab/sim/closed_loop.hpp"

namespace icestab {

/// The MPC sample period in simulation steps of dt_s: sample_s / dt_s when that is a whole
/// number ≥ 1 (to 1e-9 relative), else 0.
int MpcSampleSteps(double sample_s, double dt_s);

/// "" when sample_s is a whole number ≥ 1 of simulation steps of dt_s, else what is wrong
/// (values included). Checked by FlightSpec::Validate and by SimulateLtvMpc.
std::string MpcSamplePeriodProblem(double sample_s, double dt_s);

/// Runs the LTV-MPC loop from x0 with initial controls u0 (normally the trim).
/// @param controller built with the design model's clean trim and the sample period, which
///   must be a whole number ≥ 1 of simulation steps (else `bad_input`).
/// Of `options` it uses what ARS-LQR does except the control update, the margins and the LTV
/// analysis (not available for the MPC). Allocates only the record buffers and the QP's
/// workspace at the first solve.
ClosedLoopResult SimulateLtvMpc(const PlantInstance& plant, const DesignModel& design,
                                const FullState& x0, const ControlVector& u0,
                                LtvMpcController* controller, const ClosedLoopOptions& options);

}  // namespace icestab
