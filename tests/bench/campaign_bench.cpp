// SPDX-License-Identifier: GPL-3.0-or-later
// Campaign engine throughput (docs/performance.md): runs per second of the shipped paper
// campaigns on 1 and 2 threads, with peak resident memory and bytes on disk per run as
// counters. Each benchmark runs the whole campaign once into a fresh folder.
//   campaign_bench --benchmark_filter=Fig13     (100 runs)
//   campaign_bench --benchmark_filter=Table9    (3,900 runs)
#include <benchmark/benchmark.h>
#include <sys/resource.h>

#include <filesystem>

#include "icestab/campaign/campaign.hpp"
#include "icestab/campaign/engine.hpp"

namespace icestab {
namespace {

namespace fs = std::filesystem;

double PeakRssMiB() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return u.ru_maxrss / 1024.0;
}

std::uintmax_t FolderBytes(const fs::path& dir) {
  std::uintmax_t n = 0;
  for (const auto& e : fs::recursive_directory_iterator(dir)) {
    if (e.is_regular_file()) n += e.file_size();
  }
  return n;
}

void RunShipped(benchmark::State& state, const char* file) {
  const Campaign c = LoadCampaign(fs::path(ICESTAB_SOURCE_DIR) / file);
  const int threads = static_cast<int>(state.range(0));
  std::uintmax_t bytes = 0, frozen = 0;
  for (auto _ : state) {
    const fs::path out = fs::temp_directory_path() / "icestab_campaign_bench" / c.name;
    fs::remove_all(out);
    EngineOptions o;
    o.out = out;
    o.threads = threads;
    const CampaignOutcome r = RunCampaign(c, o);
    benchmark::DoNotOptimize(r.done);
    bytes = FolderBytes(out) - fs::file_size(out / "journal.bin");
    frozen = fs::file_size(out / "frozen.bin");
  }
  state.counters["runs"] = static_cast<double>(c.run_count);
  state.counters["runs_per_s"] =
      benchmark::Counter(static_cast<double>(c.run_count) * state.iterations(),
                         benchmark::Counter::kIsRate);
  state.counters["peak_rss_MiB"] = PeakRssMiB();
  state.counters["store_bytes_per_run"] = static_cast<double>(bytes) / c.run_count;
  state.counters["frozen_bytes_per_run"] = static_cast<double>(frozen) / c.run_count;
}

void BM_Fig13Campaign(benchmark::State& s) { RunShipped(s, "campaigns/paper/fig13_eigenvalues.toml"); }
BENCHMARK(BM_Fig13Campaign)->Arg(1)->Arg(2)->Iterations(1)->Unit(benchmark::kSecond)->UseRealTime();
void BM_Table9Campaign(benchmark::State& s) { RunShipped(s, "campaigns/paper/table9_steps.toml"); }
BENCHMARK(BM_Table9Campaign)->Arg(1)->Arg(2)->Iterations(1)->Unit(benchmark::kSecond)->UseRealTime();

}  // namespace
}  // namespace icestab

BENCHMARK_MAIN();
