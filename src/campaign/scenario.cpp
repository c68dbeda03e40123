// SPDX-License-Identifier: GPL-3.0-or-later
// Scenario files are campaigns of one run per [[scenario]] table, read by the campaign loader.
#include "icestab/campaign/scenario.hpp"

#include "icestab/campaign/campaign.hpp"
#include "icestab/common/input_error.hpp"

namespace icestab {

ScenarioFile LoadScenarioFile(const std::filesystem::path& path) {
  Campaign c = LoadCampaign(path);
  ScenarioFile file;
  file.path = path;
  file.description = c.description;
  std::vector<InputProblem> problems;
  auto problem = [&](const std::string& what, const std::string& allowed) {
    problems.push_back(InputProblem{.file = path.string(), .line = 1, .problem = what,
                                    .allowed = allowed});
  };
  if (c.run_count != static_cast<std::int64_t>(c.variants.size())) {
    problem("a scenario file runs one run per [[scenario]]: this file expands to " +
                std::to_string(c.run_count) + " runs (lists of kappa or steps, or several "
                "initial conditions)",
            "one kappa, one steps value and no [initial_conditions] count per scenario; run "
            "campaigns with `icestab run`");
  }
  if (!problems.empty()) throw InputError(problems);
  for (int v = 0; v < static_cast<int>(c.variants.size()); ++v) {
    FlightSpec flight = std::move(c.variants[v].scenario);
    ApplyPlantDraws(c, v, 0, &flight);
    file.scenarios.push_back(std::move(flight));
  }
  return file;
}

}  // namespace icestab
