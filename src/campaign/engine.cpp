// SPDX-License-Identifier: GPL-3.0-or-later
#include "icestab/campaign/engine.hpp"

#include <chrono>
#include <cstdio>
#include <mutex>
#include <stdexcept>
#include <vector>

#include <omp.h>

#include "icestab/campaign/results_store.hpp"
#include "icestab/campaign/run_execution.hpp"
#include "icestab/common/io.hpp"
#include "icestab/version.hpp"

namespace icestab {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

double SecondsSince(Clock::time_point t) {
  return std::chrono::duration<double>(Clock::now() - t).count();
}

// What opening the store found: the session's start time (kept from the first session), the
// runs still to do and how many were done before.
struct OpenedStore {
  std::string started_utc;
  std::vector<std::int64_t> pending;
  std::int64_t already_done = 0;
  bool torn_tail_repaired = false;
};

// A resume must continue the same campaign file with the same program; returns the first
// session's start time (empty when the store has no manifest yet).
std::string CheckResumable(const fs::path& dir, const Campaign& c) {
  const std::uint64_t stored = Fnv1a64(ReadFile(dir / "campaign.toml"));
  if (stored != c.hash) {
    throw std::runtime_error(
        "refusing to resume " + dir.string() + ": the campaign file changed since the run "
        "started (stored " + HashHex(stored) + ", now " + HashHex(c.hash) +
        "); restore it or run into a new --out");
  }
  if (!fs::exists(dir / "manifest.json")) return "";
  const ManifestSummary m = ReadManifest(dir);
  // A store mixing two versions' runs would not be one campaign.
  if (m.git_commit != kGitCommit) {
    throw std::runtime_error("refusing to resume " + dir.string() + ": its runs were made by "
                             "icestab " + m.git_commit + ", this is " + kGitCommit +
                             "; run into a new --out");
  }
  return m.started_utc;
}

// The ids not in the journal, ascending.
std::vector<std::int64_t> PendingRuns(const Campaign& c, const JournalScan& scan) {
  std::vector<char> done(static_cast<std::size_t>(c.run_count), 0);
  for (const JournalScan::Entry& e : scan.entries) {
    if (e.run_id >= 0 && e.run_id < c.run_count) done[static_cast<std::size_t>(e.run_id)] = 1;
  }
  std::vector<std::int64_t> pending;
  for (std::int64_t id = 0; id < c.run_count; ++id) {
    if (!done[static_cast<std::size_t>(id)]) pending.push_back(id);
  }
  return pending;
}

// Creates or reopens the store (refusing what may not be continued), cuts a torn journal tail,
// and writes the manifest at once, so that a partial directory is always readable.
OpenedStore OpenStore(const Campaign& c, const EngineOptions& options) {
  const fs::path& dir = options.out;
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) {
    throw std::runtime_error("cannot create the output folder " + dir.string() + ": " +
                             ec.message());
  }
  const bool has_store = fs::exists(dir / "journal.bin") || fs::exists(dir / "manifest.json");
  if (has_store && !options.resume) {
    throw std::runtime_error(dir.string() + " already holds campaign results; use --resume to "
                             "continue them or choose another --out");
  }
  OpenedStore store;
  JournalScan scan;
  if (has_store) {
    store.started_utc = CheckResumable(dir, c);
    scan = ScanJournal(dir, /*truncate_torn=*/true);
    store.torn_tail_repaired = scan.torn_tail;
  } else {
    WriteFileAtomic(dir / "campaign.toml", c.text);
  }
  if (store.started_utc.empty()) store.started_utc = UtcNow();
  store.pending = PendingRuns(c, scan);
  store.already_done = c.run_count - static_cast<std::int64_t>(store.pending.size());
  StoreCounts counts;
  counts.total = c.run_count;
  counts.done = store.already_done;
  WriteManifest(dir, c, counts, store.started_utc, "");
  return store;
}

// A recorded run's time series (and AN-NDI diagnostics) as their own files.
void WriteRecordedSeries(const fs::path& dir, const RunOutput& out) {
  if (out.timeseries_csv.empty()) return;
  char name[48];
  std::snprintf(name, sizeof name, "run_%08lld.csv", static_cast<long long>(out.row.run_id));
  WriteFileAtomic(dir / "timeseries" / name, out.timeseries_csv);
  if (!out.diagnostics_csv.empty()) WriteFileAtomic(dir / "diagnostics" / name, out.diagnostics_csv);
}

// The session's journal and counters, shared by the threads under one mutex.
class Session {
 public:
  Session(const Campaign& c, const EngineOptions& options, std::int64_t already_done)
      : c_(c), options_(options), already_(already_done), journal_(options.out) {}

  // Journals one finished run (unless the session is halting); may stop the session
  // (stop_after) and report progress. Thread-safe.
  void Record(const RunOutput& out) {
    std::lock_guard<std::mutex> lock(mutex_);
    if (halt_.load()) return;
    journal_.Append(out.row, out.wall_s, out.frozen_blob);
    ++journaled_;
    if (out.row.status != "ok") ++failed_;
    if (std::chrono::duration<double>(Clock::now() - last_sync_).count() > 1.0) {
      journal_.Sync();
      last_sync_ = Clock::now();
    }
    if (options_.stop_after >= 0 && journaled_ >= options_.stop_after) halt_ = true;
    Report(false);
  }
  // Keeps the first error and halts. Thread-safe.
  void Fail(const std::string& what) {
    std::lock_guard<std::mutex> lock(mutex_);
    if (error_.empty()) error_ = what;
    halt_ = true;
  }
  bool halted() const {
    return halt_.load(std::memory_order_relaxed) ||
           (options_.stop != nullptr && options_.stop->load(std::memory_order_relaxed));
  }
  // After the parallel loop: syncs the journal and rethrows the first error.
  void Close() {
    journal_.Sync();
    if (!error_.empty()) throw std::runtime_error(error_);
  }
  // Calls options.progress at most every progress_interval_s, or now when `force`.
  void Report(bool force) {
    if (!options_.progress) return;
    const auto now = Clock::now();
    if (!force && std::chrono::duration<double>(now - last_progress_).count() <
                      options_.progress_interval_s) {
      return;
    }
    last_progress_ = now;
    CampaignProgress p;
    p.done = already_ + journaled_;
    p.total = c_.run_count;
    p.failed = failed_;
    p.elapsed_s = std::chrono::duration<double>(now - start_).count();
    p.rate_per_s = p.elapsed_s > 0 ? journaled_ / p.elapsed_s : 0.0;
    p.eta_s = p.rate_per_s > 0 ? (p.total - p.done) / p.rate_per_s : 0.0;
    options_.progress(p);
  }
  std::int64_t journaled() const { return journaled_; }
  Clock::time_point start() const { return start_; }

 private:
  const Campaign& c_;
  const EngineOptions& options_;
  const std::int64_t already_;
  JournalWriter journal_;
  std::mutex mutex_;  // journal, counters, progress, first error
  std::atomic<bool> halt_{false};
  std::int64_t journaled_ = 0, failed_ = 0;
  std::string error_;
  const Clock::time_point start_ = Clock::now();
  Clock::time_point last_progress_ = start_, last_sync_ = start_;
};

// Runs the pending runs across the threads (dynamic schedule), each journaled as it ends.
void ExecutePending(const Campaign& c, const EngineOptions& options,
                    const std::vector<std::int64_t>& pending, Session* session) {
  const int threads = options.threads > 0 ? options.threads : omp_get_max_threads();
  const std::int64_t n = static_cast<std::int64_t>(pending.size());
#pragma omp parallel for schedule(dynamic, 1) num_threads(threads)
  for (std::int64_t i = 0; i < n; ++i) {
    if (session->halted()) continue;
    // Nothing may escape an OpenMP iteration: every failure becomes the first error.
    try {
      const RunOutput out = ExecuteRun(c, DescribeRun(c, pending[static_cast<std::size_t>(i)]));
      WriteRecordedSeries(options.out, out);
      session->Record(out);
    } catch (const std::exception& e) {
      session->Fail(e.what());
    }
  }
  session->Close();
}

}  // namespace

CampaignOutcome RunCampaign(const Campaign& c, const EngineOptions& options) {
  const auto t0 = Clock::now();
  const OpenedStore store = OpenStore(c, options);
  Session session(c, options, store.already_done);
  ExecutePending(c, options, store.pending, &session);

  CampaignOutcome outcome;
  outcome.total = c.run_count;
  outcome.out = options.out;
  outcome.torn_tail_repaired = store.torn_tail_repaired;
  outcome.run_this_session = session.journaled();
  outcome.interrupted = store.already_done + session.journaled() < c.run_count;
  const StoreCounts counts =
      FinalizeStore(options.out, c, store.started_utc, outcome.interrupted ? "" : UtcNow());
  outcome.done = counts.done;
  outcome.status_counts = counts.status_counts;
  outcome.complete = counts.done == c.run_count;
  outcome.wall_s = SecondsSince(t0);
  session.Report(true);
  return outcome;
}

}  // namespace icestab
