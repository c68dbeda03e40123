// SPDX-License-Identifier: GPL-3.0-or-later
// Report benchmark (docs/performance.md): the report of the 3,900-run table9_steps store,
// tables, figures (tools/report_figures.py) and index.html. The store is made first if the
// campaign benchmark has not left one in the temporary folder.
#include <benchmark/benchmark.h>
#include <sys/resource.h>

#include <filesystem>

#include "icestab/campaign/campaign.hpp"
#include "icestab/campaign/engine.hpp"
#include "icestab/report/report.hpp"

namespace icestab {
namespace {

namespace fs = std::filesystem;

void BM_ReportTable9(benchmark::State& state) {
  const Campaign c = LoadCampaign(fs::path(ICESTAB_SOURCE_DIR) / "campaigns/paper/table9_steps.toml");
  const fs::path store = fs::temp_directory_path() / "icestab_campaign_bench" / c.name;
  if (!fs::exists(store / "manifest.json")) {
    EngineOptions o;
    o.out = store;
    RunCampaign(c, o);
  }
  for (auto _ : state) {
    const ReportOutcome r = WriteReport(store, store / "report_bench");
    benchmark::DoNotOptimize(r.groups);
    if (!r.figures_note.empty()) state.SkipWithError(r.figures_note.c_str());
  }
  rusage self{}, children{};
  getrusage(RUSAGE_SELF, &self);
  getrusage(RUSAGE_CHILDREN, &children);
  state.counters["runs"] = static_cast<double>(c.run_count);
  state.counters["peak_rss_MiB"] = self.ru_maxrss / 1024.0;
  state.counters["figure_script_peak_rss_MiB"] = children.ru_maxrss / 1024.0;
}
BENCHMARK(BM_ReportTable9)->Iterations(1)->Unit(benchmark::kSecond)->UseRealTime();

}  // namespace
}  // namespace icestab

BENCHMARK_MAIN();
