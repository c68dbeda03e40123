// SPDX-License-Identifier: GPL-3.0-or-later
#pragma once
/// @file Closing the ARS-LQR loop on the nonlinear aircraft (paper §3.2.1): every N steps the
/// model is linearized at the current state, controls and icing state and every loop is
/// redesigned; in between K̄ is held. The controls are the servo's integrator states,
/// integrated with the aircraft inside each RK4 step (μ = −K̄z̄ at every stage), clamped to
/// their limits with the outward rate zeroed (anti-windup). A run never throws for numerical
/// trouble: it ends with a status and keeps everything recorded up to that point.

#include <limits>
#include <array>
#include <complex>
#include <string>
#include <string_view>
#include <vector>

#include "icestab/control/ars_lqr.hpp"
#include "icestab/control/margins.hpp"
#include "icestab/model/aircraft.hpp"
#include "icestab/model/icing.hpp"
#include "icestab/model/plant.hpp"
#include "icestab/sim/metrics.hpp"
#include "icestab/sim/ltv.hpp"
#include "icestab/sim/open_loop.hpp"

namespace icestab {

/// How the controls follow μ (docs/controller.md, "Control update").
enum class ControlUpdate {
  kContinuous,  ///< integrated with the aircraft in each RK4 stage (the design's servo law)
  kDiscrete,    ///< held over a step, then u += dt·μ(t_k) — unstable with the paper's weights
};
std::string_view ToString(ControlUpdate u);

struct FrozenRecord;

struct ClosedLoopOptions {
  SimulationOptions simulation;
  double h_ref_m = 1713.0;  ///< altitude reference (m)
  double u_ref_mps = 57.25; ///< body-x velocity reference (m/s), paper §4
  int steps = 3;            ///< N: redesign every N simulation steps (paper: 3)
  ControlUpdate update = ControlUpdate::kContinuous;
  /// Each simulation step is integrated with the fewest equal RK4 sub-steps h such that
  /// |λ|·h ≤ this for every closed-loop eigenvalue of the current design (RK4 is stable to
  /// |λh| ≈ 2.8; the servo poles of the paper's weights reach |λ| ≈ 28 rad/s, so one 0.1 s
  /// step would be unstable). 0 disables sub-stepping. docs/controller.md.
  double rk4_max_eig_step = 1.0;
  int max_substeps = 64;  ///< upper bound on the sub-steps of one simulation step
  /// A run ends `saturated` when a control stays at a limit longer than this (s).
  double saturation_limit_s = 5.0;
  /// Settling: the run is settled once |h − h_ref| ≤ settle_h_m and |u − u_ref| ≤ settle_u_mps
  /// for good; settling_time_s is the last time either band was left (0 if never).
  double settle_h_m = 1.0;
  double settle_u_mps = 0.5;
  /// α of the trim the comparison metrics measure max |α − α_trim| from; NaN: α of x0.
  double alpha_trim_rad = std::numeric_limits<double>::quiet_NaN();
  /// At every redesign, also the eigenvalues of the whole frozen closed loop: the Jacobian of
  /// the closed-loop vector field (aircraft, controls, sequential commands; icing frozen at t)
  /// by central differences. For `full` they equal λ(Ā − B̄K̄) (a similarity); for `sequential`
  /// they are the coupled spectrum the loop-wise certificates do not cover. Off by default
  /// (~6 µs per redesign). docs/controller.md, "Coupled closed-loop spectrum".
  bool coupled_spectrum = false;
  /// At every redesign, the robustness margins of the loop as flown (`analysis.margins`,
  /// docs/margins.md): broken at the plant inputs, the whole implemented controller around the
  /// plant's linearization at that time (with its actuators). Off by default.
  bool margins = false;
  /// The time-varying closed loop along the run (`analysis.ltv`, docs/ltv.md): the transition
  /// matrix of the variational system integrated with the flight's own RK4 stages, its growth
  /// over the run and over windows, and a certificate. Off by default.
  bool ltv = false;
  LtvOptions ltv_options;
  /// Hold the gains of another flight instead of the new designs' (the k-th redesign applies
  /// the K̄ of `replay_gains`' records of redesign k; the records of this flight keep their own
  /// designs). For sensitivity studies with the gain schedule fixed, e.g. the variational
  /// test of docs/ltv.md. Null: the designs' own gains.
  const std::vector<FrozenRecord>* replay_gains = nullptr;
  bool record_time_series = true;
  bool record_frozen = true;
  /// The optimal-cost bound of the run (`analysis.optimal_bound`, sim/optimal_bound.hpp): the
  /// loop records the controls J charges at every step (ClosedLoopResult::charged_controls),
  /// the start of Fly()'s SQP. Off by default.
  bool optimal_bound = false;
  std::string Validate() const;
};


/// One time-series row: the open-loop columns plus μ, Λ (loop 0) and saturation flags.
struct ClosedLoopSample {
  TimeSample base;
  double mu_e = 0.0;      ///< δė (rad/s)
  double mu_t = 0.0;      ///< δṫ (1/s)
  double lambda = 0.0;    ///< Λ of the first loop in force
  bool sat_e = false;     ///< elevator at a limit
  bool sat_t = false;     ///< throttle at a limit
  double w_cmd = 0.0;     ///< sequential: the outer loop's commands
  double q_cmd = 0.0;
  /// The servo's commanded controls (base.delta_e/t are what the aircraft sees: the actuator
  /// positions when the plant has actuators, else these).
  double delta_e_cmd = 0.0;
  double delta_t_cmd = 0.0;
  double u_gust = 0.0;        ///< the gust held over the step (m/s; 0 without turbulence)
  double w_gust = 0.0;
  double ice_believed = 0.0;  ///< the design model's ice fraction ŝ(t) (base.ice is the plant's)
};

/// Eigenvalues of the coupled closed loop (of the plant, as flown): at most 11 states (h, w, q,
/// θ, u, δe, δt, w_cmd, q_cmd, and the actuator positions when the plant has actuators; states
/// whose rate is identically zero, e.g. unused commands, are left out: each only adds an exact
/// zero eigenvalue).
using CoupledEigenvalues = Eigen::Matrix<std::complex<double>, Eigen::Dynamic, 1, 0, 11, 1>;

/// One loop's design at one frozen time.
struct FrozenRecord {
  double t = 0.0;
  int loop = 0;
  LoopDesign design;  ///< what the controller believes (its design model's loop)
  TrueLoop true_loop;  ///< the same gain on the plant at that time (docs/plant.md)
  /// With ClosedLoopOptions::coupled_spectrum: the coupled closed loop at t (the same for every
  /// loop of that time); NaN and empty otherwise.
  double coupled_abscissa = std::numeric_limits<double>::quiet_NaN();
  CoupledEigenvalues coupled_eigenvalues;
  /// With ClosedLoopOptions::margins: the margins of the loop as flown at t (the same for every
  /// loop of that time); status kNotRun otherwise.
  LoopMargins margins;
};

struct ClosedLoopSummary {
  FlightStatus status = FlightStatus::kOk;
  std::string message = "not run";
  /// J = Σ dt·[(h − h_ref)² + (u − u_ref)² + (δe − δe₀)² + (δt − δt₀)²] over the steps
  /// (values after each step; δe₀, δt₀ the trim controls). docs/controller.md.
  double cost_J = 0.0;
  double cost_lqr = 0.0;  ///< Σ dt·(z̄'Qz̄ + μ'Rμ) over loops and steps
  double max_abs_h_err_m = 0.0;
  double max_abs_u_err_mps = 0.0;
  double final_h_err_m = 0.0;
  double final_u_err_mps = 0.0;
  double max_climb_rate_mps = 0.0;   ///< max ḣ
  double max_cl_abscissa = 0.0;      ///< max over frozen times and loops
  double min_certificate_margin = 0.0;  ///< min of −Λ_i − abscissa_i
  /// The same of the true loops (the applied gains on the plant, docs/plant.md)
  double max_true_cl_abscissa = 0.0;
  double min_true_certificate_margin = 0.0;
  /// max over frozen times of the coupled closed loop's abscissa (coupled_spectrum; else NaN)
  double max_coupled_abscissa = std::numeric_limits<double>::quiet_NaN();
  /// With ClosedLoopOptions::margins, the worst over the run's frozen times (NaN when off):
  /// min over channels of the phase and delay margins, the simultaneous disk margin and its
  /// gain and phase margins, and the lower gain margin closest to 0 dB.
  double min_pm_deg = std::numeric_limits<double>::quiet_NaN();
  double min_delay_margin_s = std::numeric_limits<double>::quiet_NaN();
  double min_disk_alpha = std::numeric_limits<double>::quiet_NaN();
  double min_disk_gm_db = std::numeric_limits<double>::quiet_NaN();
  double min_disk_pm_deg = std::numeric_limits<double>::quiet_NaN();
  double max_gm_low_db = std::numeric_limits<double>::quiet_NaN();
  int margin_failures = 0;  ///< frozen times whose margins could not be computed
  double lambda_min = 0.0;
  double lambda_max = 0.0;
  int n_redesigns = 0;
  double max_riccati_rel_residual = 0.0;
  int saturated_steps = 0;           ///< steps ending with a control at a limit
  int max_substeps_used = 1;         ///< largest RK4 sub-step count of any step
  double settling_time_s = 0.0;      ///< see ClosedLoopOptions::settle_h_m
  double t_end_s = 0.0;              ///< time reached
  ComparisonMetrics metrics;         ///< sim/metrics.hpp, the same for every controller
  // AN-NDI only (zero for ARS-LQR): observer errors and RBF weights (docs/controller.md).
  std::array<double, 3> max_observer_error{};  ///< max |x − x_a| of the u̇, ẇ, q̇ channels
  double max_weight_norm = 0.0;                ///< max over time and channels of ‖Ŵ_i‖
  /// With ClosedLoopOptions::ltv: the time-varying closed loop (docs/ltv.md); not computed else.
  LtvSummary ltv;
  // LTV-MPC only (zero for the others): QPs solved, those that did not end `solved` (their
  // move was the fallback's), the most and the mean interior-point iterations of a QP, and
  // redesigns whose discretization or DARE failed (previous model kept). docs/controller.md.
  int mpc_qp_solves = 0;
  int mpc_qp_failures = 0;
  int mpc_max_iterations = 0;
  double mpc_mean_iterations = 0.0;
  int mpc_redesign_failures = 0;
  /// With ClosedLoopOptions::optimal_bound (Fly() computes it after the flight; docs/
  /// controller.md, "Optimal-cost bound"): J* of the full-horizon optimal control of the plant
  /// over the run's counted steps, the KKT residual where the SQP stopped, and its status
  /// (sim/optimal_bound.hpp's names). NaN, NaN and "" when not computed.
  double optimal_cost_J = std::numeric_limits<double>::quiet_NaN();
  double optimal_kkt_residual = std::numeric_limits<double>::quiet_NaN();
  std::string optimal_status;
};

struct ClosedLoopResult {
  ClosedLoopSummary summary;
  std::vector<ClosedLoopSample> samples;
  std::vector<FrozenRecord> frozen;
  /// With ClosedLoopOptions::ltv: the windows' growth, and Φ(t_end, 0) =
  /// ltv_transition·e^{ltv_log_scale} in the state order of docs/ltv.md.
  std::vector<LtvWindow> ltv_windows;
  LtvMatrix ltv_transition;
  double ltv_log_scale = 0.0;
  /// With ClosedLoopOptions::optimal_bound: the controls the aircraft saw at the end of each
  /// counted step, as J charges them (one per step of J's sum).
  std::vector<ControlVector> charged_controls;
};

/// Runs the closed loop from x0 with initial controls u0 (normally the trim).
/// @param controller built with the clean trim's A_0, B_0; redesigned during the run.
/// Options that fail Validate() end the run `bad_input` before it starts. Allocates only the
/// record buffers, before the loop; a step and a redesign allocate nothing.
/// The plant is the design model: `ac` with `icing`, exact (today's loop).
ClosedLoopResult SimulateArsLqr(const Aircraft& ac, const IcingModel& icing, const FullState& x0,
                                const ControlVector& u0, ArsLqrController* controller,
                                const ClosedLoopOptions& options);

/// The plant a closed loop flies: the true aircraft and its icing (both outliving the flight),
/// what else makes it differ from the nominal aircraft, and the trim that sets the turbulence
/// scales.
struct PlantInstance {
  const Aircraft* aircraft = nullptr;
  const IcingModel* icing = nullptr;
  PlantSpec spec;
  double trim_altitude_m = 0.0;
  double trim_airspeed_mps = 0.0;
};

/// The plant `ac` with `icing` (both outliving the flight), `spec`, trimmed at `trim` (the
/// state whose altitude and airspeed set the turbulence scales).
PlantInstance MakePlant(const Aircraft& ac, const IcingModel& icing, const StateVector& trim,
                        const PlantSpec& spec = {});

/// The loop with the plant apart from the controller's design model: every redesign linearizes
/// `design` at the measured state, the commanded controls and t; the servo is fed the plant's
/// measured state and state derivative; the aircraft integrated is `plant`'s, its actuators
/// inside the RK4 stages. Each frozen record carries the true loop beside the believed one.
/// @param controller built with the design model's clean trim A_0, B_0.
ClosedLoopResult SimulateArsLqr(const PlantInstance& plant, const DesignModel& design,
                                const FullState& x0, const ControlVector& u0,
                                ArsLqrController* controller, const ClosedLoopOptions& options);

}  // namespace icestab
