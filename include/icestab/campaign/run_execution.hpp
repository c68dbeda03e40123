// SPDX-License-Identifier: GPL-3.0-or-later
#pragma once
/// @file One run of a campaign: its flight (the variant's, with the run's κ, N and initial
/// condition) flown and turned into the records the results store keeps.

#include "icestab/campaign/campaign.hpp"
#include "icestab/campaign/results_store.hpp"

namespace icestab {

/// Runs one run of a campaign (trim, perturbed initial state, closed or open loop). Never
/// throws for numerical trouble: failures are statuses in the row.
RunOutput ExecuteRun(const Campaign& c, const RunSpec& run);

}  // namespace icestab
