// SPDX-License-Identifier: GPL-3.0-or-later
// Campaign engine throughput (docs/performance.md): runs per second of the shipped paper
// campaigns on 1 and 2 threads, with peak resident memory and bytes on disk per run as
// counters. Each benchmark runs the whole campaign once into a fresh folder.
//   campaign_bench --benchmark_filter=Fig13     (100 runs)
//   campaign_bench --benchmark_filter=Table9    (3,900 runs)
// and the journal scan of a hostile journal (issue 18):
//   campaign_bench --benchmark_filter=HostileJournal
#include <benchmark/benchmark.h>
#include <sys/resource.h>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>

#include "icestab/campaign/campaign.hpp"
#include "icestab/campaign/engine.hpp"
#include "icestab/campaign/journal.hpp"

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

// ScanJournal of one valid record, a region of fake record headers ("ISJR", 28 bytes each,
// every one claiming a record up to the end of the file, its CRC wrong) of range(0) KiB, then
// two valid records: the scan resynchronises once, past every fake (tests/campaign/
// journal_test.cpp checks the result). Counter: the hostile region's MB per second.
void BM_ScanHostileJournal(benchmark::State& state) {
  RunRow row;
  row.status = "ok";
  std::string journal = EncodeJournalRecord(row, 0.5, std::string(300, 'f'));
  std::string tail;
  for (int r = 1; r <= 2; ++r) {
    row.run_id = r;
    tail += EncodeJournalRecord(row, 0.5, std::string(200, 'g'));
  }
  const std::uint64_t fakes = static_cast<std::uint64_t>(state.range(0)) * 1024 / 28;
  const std::uint64_t total = journal.size() + 28 * fakes + tail.size();
  for (std::uint64_t i = 0; i < fakes; ++i) {
    char h[28] = {'I', 'S', 'J', 'R'};
    const std::uint32_t row_len = static_cast<std::uint32_t>(total - journal.size() - 28);
    std::memcpy(h + 12, &row_len, 4);
    journal.append(h, 28);
  }
  journal += tail;
  const fs::path dir = fs::temp_directory_path() / "icestab_campaign_bench" / "hostile_journal";
  fs::create_directories(dir);
  std::ofstream(dir / "journal.bin", std::ios::binary | std::ios::trunc) << journal;
  for (auto _ : state) {
    const JournalScan scan = ScanJournal(dir, false);
    if (scan.entries.size() != 3 || scan.damaged.size() != 1) state.SkipWithError("wrong scan");
    benchmark::DoNotOptimize(scan.valid_bytes);
  }
  state.counters["hostile_MB_per_s"] = benchmark::Counter(
      static_cast<double>(28 * fakes) * 1e-6 * state.iterations(), benchmark::Counter::kIsRate);
  fs::remove_all(dir);
}
BENCHMARK(BM_ScanHostileJournal)->Arg(64)->Arg(256)->Arg(1024)->Arg(10240)
    ->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace icestab

BENCHMARK_MAIN();
