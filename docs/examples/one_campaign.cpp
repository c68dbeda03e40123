// SPDX-License-Identifier: GPL-3.0-or-later
// One campaign from C++ (docs/api.md): campaigns/smoke.toml (16 runs) into a results store,
// then its runs read back.
#include <cstdio>
#include <filesystem>

#include "icestab/campaign/campaign.hpp"
#include "icestab/campaign/engine.hpp"
#include "icestab/campaign/results_reader.hpp"

int main(int argc, char** argv) {
  using namespace icestab;
  const std::filesystem::path out = argc > 1 ? argv[1] : "results/smoke_from_cpp";
  const Campaign campaign = LoadCampaign("campaigns/smoke.toml");  // throws InputError
  EngineOptions options;
  options.out = out;
  options.threads = 2;
  const CampaignOutcome outcome = RunCampaign(campaign, options);  // crash-safe; resumable

  const ResultsReader results(out);
  for (const RunRow& run : results.runs()) {
    std::printf("run %lld: kappa %g, N %d, %s, J = %.6g\n", static_cast<long long>(run.run_id),
                run.kappa, run.steps, run.status.c_str(), run.cost_J);
  }
  return outcome.complete ? 0 : 1;
}
