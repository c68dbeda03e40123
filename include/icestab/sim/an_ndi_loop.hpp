// SPDX-License-Identifier: GPL-3.0-or-later
#pragma once
/// @file Closing the AN-NDI loop on the nonlinear aircraft (paper §3.1, Table 2). Every
/// simulation step the controller is sampled at the measured state (z-score statistics,
/// k-means centres, Φ, Eq. 31); over the step the controls and Φ are held and the aircraft, the
/// disturbance observer (Eq. 23) and the RBF weights (Eq. 29) are integrated together by RK4.
/// The run records what an ARS-LQR run records (no frozen-time designs: AN-NDI has none) and
/// its own diagnostics. With ClosedLoopOptions::margins every sample's control law is
/// linearized with its adaptation held and the margins of the sampled loop are computed
/// (docs/controller.md, "AN-NDI margins"); the summary's worst margins are over the samples.
/// A run never throws for numerical trouble.

#include <vector>

#include "icestab/control/an_ndi.hpp"
#include "icestab/model/icing.hpp"
#include "icestab/sim/closed_loop.hpp"

namespace icestab {

/// One diagnostic row per sample (docs/results-format.md, an_ndi.csv).
struct AnNdiDiagnostic {
  double t = 0.0;
  ChannelVector e_a = ChannelVector::Zero();     ///< observer error x − x_a
  ChannelVector d_hat = ChannelVector::Zero();   ///< RBF estimate Ŵᵀ Φ
  ChannelVector d_true = ChannelVector::Zero();  ///< the icing's true d = F_iced − F_clean at (x, u)
  ChannelVector weight_norm = ChannelVector::Zero();  ///< ‖Ŵ_i‖
  RbfWeights weights = RbfWeights::Zero();
  RbfCentres centres = RbfCentres::Zero();
  RbfFeatures phi = RbfFeatures::Zero();
  double theta_cmd = 0.0;
  double q_cmd = 0.0;
  double climb_cmd = 0.0;
  double g_condition = 0.0;
  /// With ClosedLoopOptions::margins: the margins of the sampled loop of this sample
  /// (AnNdiSampledLoop, MarginAnalyzer::ComputeDiscrete); status kNotRun on the final row
  /// (no sample there) and when off.
  LoopMargins margins;
};

struct AnNdiResult {
  ClosedLoopResult loop;  ///< samples and summary as for ARS-LQR; `frozen` stays empty
  std::vector<AnNdiDiagnostic> diagnostics;  ///< when options.record_time_series
};

/// Runs AN-NDI from x0 with initial controls u0 (normally the trim). Of `options` it uses the
/// simulation settings, the references, the saturation limit, the settling bands,
/// alpha_trim_rad and the record switches (steps, control update and the eigenvalue-based RK4
/// sub-stepping are ARS-LQR's) and `margins`. Each 0.1 s step is integrated with `substeps`
/// equal RK4 sub-steps. Allocates only the record buffers (and, with margins, one analyzer).
AnNdiResult SimulateAnNdi(const Aircraft& ac, const IcingModel& icing, const FullState& x0,
                          const ControlVector& u0, const AnNdiOptions& controller_options,
                          const ClosedLoopOptions& options, int substeps = 1);

/// The same with the plant apart from the controller's model (docs/plant.md): AN-NDI's nominal
/// model is the clean `believed` aircraft (it knows no ice; its adaptation learns it), the
/// aircraft integrated is the plant's, with its actuators inside the RK4 stages, its gusts,
/// and the controller sampling the measured state.
AnNdiResult SimulateAnNdi(const Aircraft& believed, const PlantInstance& plant,
                          const FullState& x0, const ControlVector& u0,
                          const AnNdiOptions& controller_options, const ClosedLoopOptions& options,
                          int substeps = 1);

}  // namespace icestab
