// SPDX-License-Identifier: GPL-3.0-or-later
#include "icestab/campaign/engine.hpp"

#include <chrono>
#include <cstdio>
#include <fstream>
#include <mutex>
#include <sstream>
#include <stdexcept>
#include <vector>

#include <omp.h>

#include "icestab/campaign/results_store.hpp"
#include "icestab/campaign/run_execution.hpp"
#include "icestab/common/text.hpp"
#include "icestab/version.hpp"

namespace icestab {
namespace {

namespace fs = std::filesystem;

std::string ReadText(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::string HashText(std::uint64_t h) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(h));
  return buf;
}

}  // namespace

CampaignOutcome RunCampaign(const Campaign& c, const EngineOptions& options) {
  const auto t0 = std::chrono::steady_clock::now();
  CampaignOutcome outcome;
  outcome.total = c.run_count;
  outcome.out = options.out;
  const fs::path& dir = options.out;
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) throw std::runtime_error("cannot create the output folder " + dir.string() + ": " + ec.message());

  const bool has_store = fs::exists(dir / "journal.bin") || fs::exists(dir / "manifest.json");
  std::string started = UtcNow();
  std::vector<char> done(static_cast<std::size_t>(c.run_count), 0);
  if (has_store && !options.resume) {
    throw std::runtime_error(dir.string() + " already holds campaign results; use --resume to "
                             "continue them or choose another --out");
  }
  if (has_store) {
    // The campaign file must be the one the store was made from.
    const std::string stored = ReadText(dir / "campaign.toml");
    if (Fnv1a64(stored) != c.hash) {
      throw std::runtime_error(
          "refusing to resume " + dir.string() + ": the campaign file changed since the run "
          "started (stored " + HashText(Fnv1a64(stored)) + ", now " + HashText(c.hash) +
          "); restore it or run into a new --out");
    }
    // And the same program: a store mixing two versions' runs would not be one campaign.
    const std::string m0 = ReadText(dir / "manifest.json");
    const std::size_t c0 = m0.find("\"git_commit\": \"");
    if (c0 != std::string::npos) {
      const std::string stored_commit = m0.substr(c0 + 15, m0.find('"', c0 + 15) - (c0 + 15));
      if (stored_commit != kGitCommit) {
        throw std::runtime_error("refusing to resume " + dir.string() + ": its runs were made by "
                                 "icestab " + stored_commit + ", this is " + kGitCommit +
                                 "; run into a new --out");
      }
    }
    const JournalScan scan = ScanJournal(dir, /*truncate_torn=*/true);
    outcome.torn_tail_repaired = scan.torn_tail;
    for (const JournalScan::Entry& e : scan.entries) {
      if (e.run_id >= 0 && e.run_id < c.run_count) done[static_cast<std::size_t>(e.run_id)] = 1;
    }
    const std::string m = ReadText(dir / "manifest.json");
    const std::size_t p = m.find("\"started_utc\": \"");
    if (p != std::string::npos) started = m.substr(p + 16, 20);
  } else {
    WriteFileAtomic(dir / "campaign.toml", c.text);
  }
  std::vector<std::int64_t> pending;
  for (std::int64_t id = 0; id < c.run_count; ++id) {
    if (!done[static_cast<std::size_t>(id)]) pending.push_back(id);
  }
  const std::int64_t already = c.run_count - static_cast<std::int64_t>(pending.size());
  // A manifest exists from the start, so that a partial directory is always readable.
  {
    StoreCounts counts;
    counts.total = c.run_count;
    counts.done = already;
    WriteManifest(dir, c, counts, started, "");
  }

  JournalWriter journal(dir);
  std::mutex mutex;  // journal, counters, progress, first error
  std::int64_t journaled = 0, failed = 0;
  std::string error;
  auto last_progress = std::chrono::steady_clock::now();
  auto report = [&](bool force) {
    if (!options.progress) return;
    const auto now = std::chrono::steady_clock::now();
    if (!force && std::chrono::duration<double>(now - last_progress).count() <
                      options.progress_interval_s) {
      return;
    }
    last_progress = now;
    CampaignProgress p;
    p.done = already + journaled;
    p.total = c.run_count;
    p.failed = failed;
    p.elapsed_s = std::chrono::duration<double>(now - t0).count();
    p.rate_per_s = p.elapsed_s > 0 ? journaled / p.elapsed_s : 0.0;
    p.eta_s = p.rate_per_s > 0 ? (p.total - p.done) / p.rate_per_s : 0.0;
    options.progress(p);
  };

  const int threads = options.threads > 0 ? options.threads : omp_get_max_threads();
  const std::int64_t n = static_cast<std::int64_t>(pending.size());
  std::atomic<bool> halt{false};
  auto last_sync = std::chrono::steady_clock::now();
#pragma omp parallel for schedule(dynamic, 1) num_threads(threads)
  for (std::int64_t i = 0; i < n; ++i) {
    if (halt.load(std::memory_order_relaxed) ||
        (options.stop != nullptr && options.stop->load(std::memory_order_relaxed))) {
      continue;
    }
    // Nothing may escape an OpenMP iteration: every failure becomes the first error.
    try {
      const RunSpec spec = DescribeRun(c, pending[static_cast<std::size_t>(i)]);
      const RunOutput out = ExecuteRun(c, spec);
      if (!out.timeseries_csv.empty()) {
        char name[48];
        std::snprintf(name, sizeof name, "run_%08lld.csv", static_cast<long long>(spec.id));
        WriteFileAtomic(dir / "timeseries" / name, out.timeseries_csv);
        if (!out.diagnostics_csv.empty()) {
          WriteFileAtomic(dir / "diagnostics" / name, out.diagnostics_csv);
        }
      }
      std::lock_guard<std::mutex> lock(mutex);
      if (!halt.load()) {
        journal.Append(out);
        ++journaled;
        if (out.row.status != "ok") ++failed;
        const auto now = std::chrono::steady_clock::now();
        if (std::chrono::duration<double>(now - last_sync).count() > 1.0) {
          journal.Sync();
          last_sync = now;
        }
        if (options.stop_after >= 0 && journaled >= options.stop_after) halt = true;
        report(false);
      }
    } catch (const std::exception& e) {
      std::lock_guard<std::mutex> lock(mutex);
      if (error.empty()) error = e.what();
      halt = true;
    }
  }
  journal.Sync();
  if (!error.empty()) throw std::runtime_error(error);

  outcome.run_this_session = journaled;
  outcome.interrupted = already + journaled < c.run_count;
  const StoreCounts counts = FinalizeStore(dir, c, started, outcome.interrupted ? "" : UtcNow());
  outcome.done = counts.done;
  outcome.status_counts = counts.status_counts;
  outcome.complete = counts.done == c.run_count;
  outcome.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  report(true);
  return outcome;
}

}  // namespace icestab
