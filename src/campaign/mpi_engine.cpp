// SPDX-License-Identifier: GPL-3.0-or-later
// A campaign over the ranks of an MPI job (mpi_engine.hpp): rank 0 keeps the store and hands
// out chunks of run ids; every rank runs flights on its OpenMP threads; finished runs travel to
// rank 0 as encoded journal records. MPI is called from each rank's main thread only.
#include "icestab/campaign/mpi_engine.hpp"

#include <mpi.h>
#include <omp.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstring>
#include <deque>
#include <limits>
#include <mutex>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "binary.hpp"
#include "engine_internal.hpp"
#include "icestab/campaign/run_execution.hpp"

namespace icestab {
namespace {

using namespace engine_detail;
using binary::Get;
using binary::Put;

// Messages. Start (0 → r): i32 1 when the store is open, 0 when it could not be (the job
// ends). Request (r → 0): i32 the rank's threads. Work (0 → r): i64 run ids, none when there
// is no more work. Records (r → 0): entries [u32 ts_len, u32 diag_len, u32 failed, time series,
// diagnostics, journal record]. Done (r → 0): the rank's first error ("" when none); the rank
// sends nothing more. Exit (0 → r): i32 the job's exit code.
enum Tag : int { kTagStart = 1, kTagRequest, kTagWork, kTagRecords, kTagDone, kTagExit };

// A waiting rank sleeps between polls (MPI's blocking calls would spin on a core): from
// kPollMin, doubling while nothing arrives, up to kPollMax.
constexpr auto kPollMin = std::chrono::microseconds(50);
constexpr auto kPollMax = std::chrono::microseconds(2000);

class Backoff {
 public:
  void Idle() {
    std::this_thread::sleep_for(sleep_);
    sleep_ = std::min(2 * sleep_, std::chrono::microseconds(kPollMax));
  }
  void Reset() { sleep_ = kPollMin; }

 private:
  std::chrono::microseconds sleep_ = kPollMin;
};
// Chunks of run ids: a share of what remains (guided), at most this many.
constexpr std::int64_t kMaxChunk = 64;

void Send(int dest, int tag, std::string_view bytes) {
  MPI_Send(bytes.data(), static_cast<int>(bytes.size()), MPI_BYTE, dest, tag, MPI_COMM_WORLD);
}

// Receives a waiting message from `source` with `tag` (MPI_ANY_* allowed) into *buf; false
// when there is none. Sets *from and *got_tag.
bool TryRecv(int source, int tag, std::string* buf, int* from, int* got_tag) {
  int flag = 0;
  MPI_Status st;
  MPI_Iprobe(source, tag, MPI_COMM_WORLD, &flag, &st);
  if (!flag) return false;
  int n = 0;
  MPI_Get_count(&st, MPI_BYTE, &n);
  buf->resize(static_cast<std::size_t>(n));
  MPI_Recv(buf->data(), n, MPI_BYTE, st.MPI_SOURCE, st.MPI_TAG, MPI_COMM_WORLD,
           MPI_STATUS_IGNORE);
  *from = st.MPI_SOURCE;
  *got_tag = st.MPI_TAG;
  return true;
}

// Waits (polling) for a message from `source` with `tag`.
void PollRecv(int source, int tag, std::string* buf) {
  int from = 0, got = 0;
  Backoff backoff;
  while (!TryRecv(source, tag, buf, &from, &got)) backoff.Idle();
}

std::string Int32Bytes(std::int32_t v) {
  std::string s;
  Put<std::int32_t>(&s, v);
  return s;
}

int ThreadsOf(const EngineOptions& options) {
  return options.threads > 0 ? options.threads : omp_get_max_threads();
}

// Rank 0's pending runs, taken one at a time by its own threads and in chunks for the others.
class Dispenser {
 public:
  Dispenser(const std::vector<std::int64_t>& pending, const Session& session, int world_threads)
      : pending_(pending), session_(session), world_threads_(std::max(1, world_threads)) {}

  bool TakeOne(std::int64_t* id) {
    std::lock_guard<std::mutex> lock(mutex_);
    if (session_.halted() || next_ == pending_.size()) return false;
    *id = pending_[next_++];
    return true;
  }
  // A chunk (guided: a share of what remains, 1 … kMaxChunk); empty when there is no more
  // work or the session is halting.
  std::vector<std::int64_t> TakeChunk() {
    std::lock_guard<std::mutex> lock(mutex_);
    if (session_.halted() || next_ == pending_.size()) return {};
    const std::int64_t remaining = static_cast<std::int64_t>(pending_.size() - next_);
    const std::int64_t n = std::clamp<std::int64_t>(remaining / (2 * world_threads_), 1, kMaxChunk);
    std::vector<std::int64_t> chunk(pending_.begin() + static_cast<std::ptrdiff_t>(next_),
                                    pending_.begin() + static_cast<std::ptrdiff_t>(next_ + n));
    next_ += static_cast<std::size_t>(n);
    return chunk;
  }

 private:
  const std::vector<std::int64_t>& pending_;
  const Session& session_;
  const std::int64_t world_threads_;
  std::mutex mutex_;
  std::size_t next_ = 0;
};

// Journals the records of one Records message from `rank`; returns how many.
std::int64_t Ingest(const Campaign& c, const EngineOptions& options, int rank,
                    std::string_view batch, Session* session) {
  std::int64_t records = 0;
  std::size_t p = 0;
  const auto bad = [&](const std::string& what) {
    session->Fail("rank " + std::to_string(rank) + " sent a malformed record (" + what + ")");
    return records;
  };
  while (p < batch.size()) {
    if (batch.size() - p < 12) return bad("short header");
    const std::size_t ts_len = Get<std::uint32_t>(batch.data() + p);
    const std::size_t diag_len = Get<std::uint32_t>(batch.data() + p + 4);
    const bool failed = Get<std::uint32_t>(batch.data() + p + 8) != 0;
    p += 12;
    if (batch.size() - p < ts_len + diag_len) return bad("short time series");
    const std::string_view ts = batch.substr(p, ts_len), diag = batch.substr(p + ts_len, diag_len);
    p += ts_len + diag_len;
    std::int64_t id = 0;
    std::size_t n = 0;
    if (!CheckJournalRecord(batch.substr(p), &id, &n)) return bad("length or CRC");
    if (id < 0 || id >= c.run_count || !options.shard.Contains(id)) {
      return bad("run id " + std::to_string(id) + " not of this store");
    }
    WriteRecordedSeries(options.out, id, ts, diag);
    session->RecordEncoded(batch.substr(p, n), failed);
    p += n;
    ++records;
  }
  return records;
}

CampaignOutcome RunRank0(const Campaign& c, const EngineOptions& options, const MpiWorld& world,
                         int world_threads) {
  const auto t0 = Clock::now();
  OpenedStore store;
  std::string open_error;
  try {
    store = OpenStore(c, options);
  } catch (const std::exception& e) {
    open_error = e.what();
  }
  for (int r = 1; r < world.size(); ++r) Send(r, kTagStart, Int32Bytes(open_error.empty()));
  if (!open_error.empty()) throw std::runtime_error(open_error);

  Session session(options, store.total, store.already_done);
  Dispenser dispenser(store.pending, session, world_threads);
  const int threads = ThreadsOf(options);
  // Rank 0's own share, on its threads; this (main) thread serves the other ranks.
  std::thread compute([&] {
#pragma omp parallel num_threads(threads)
    {
      std::int64_t id = 0;
      while (dispenser.TakeOne(&id)) {
        try {
          const RunOutput out = ExecuteRun(c, DescribeRun(c, id));
          WriteRecordedSeries(options.out, id, out.timeseries_csv, out.diagnostics_csv);
          session.Record(out);
        } catch (const std::exception& e) {
          session.Fail(e.what());
        }
      }
    }
  });
  CampaignOutcome ingest;
  int active = world.size() - 1;
  std::string buf;
  Backoff backoff;
  while (active > 0) {
    const auto t = Clock::now();
    int from = 0, tag = 0;
    if (!TryRecv(MPI_ANY_SOURCE, MPI_ANY_TAG, &buf, &from, &tag)) {
      backoff.Idle();
      continue;
    }
    backoff.Reset();
    if (tag == kTagRequest) {
      const std::vector<std::int64_t> chunk = dispenser.TakeChunk();
      std::string reply;
      for (std::int64_t id : chunk) Put<std::int64_t>(&reply, id);
      Send(from, kTagWork, reply);
    } else if (tag == kTagRecords) {
      try {
        ingest.ingested_records += Ingest(c, options, from, buf, &session);
      } catch (const std::exception& e) {
        session.Fail(e.what());
      }
      ingest.ingested_bytes += buf.size();
      ingest.ingest_busy_s += std::chrono::duration<double>(Clock::now() - t).count();
    } else if (tag == kTagDone) {
      --active;
      if (!buf.empty()) session.Fail("rank " + std::to_string(from) + ": " + buf);
    }
  }
  compute.join();
  session.Close();
  CampaignOutcome outcome = CloseStore(c, options, store, &session, t0);
  outcome.ranks = world.size();
  outcome.ingested_records = ingest.ingested_records;
  outcome.ingested_bytes = ingest.ingested_bytes;
  outcome.ingest_busy_s = ingest.ingest_busy_s;
  return outcome;
}

// A worker rank's ids: added by the main thread, taken by the OpenMP threads.
class WorkQueue {
 public:
  void Add(const std::vector<std::int64_t>& ids) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      ids_.insert(ids_.end(), ids.begin(), ids.end());
    }
    cv_.notify_all();
  }
  // No more ids will come: the threads finish what is queued.
  void Close() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      closed_ = true;
    }
    cv_.notify_all();
  }
  // Stop: what is queued is dropped (it stays pending in the store).
  void Abort() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      ids_.clear();
      closed_ = true;
    }
    cv_.notify_all();
  }
  // The next id, waiting for one; false when closed and empty.
  bool Pop(std::int64_t* id) {
    std::unique_lock<std::mutex> lock(mutex_);
    cv_.wait(lock, [&] { return !ids_.empty() || closed_; });
    if (ids_.empty()) return false;
    *id = ids_.front();
    ids_.pop_front();
    return true;
  }
  std::size_t size() {
    std::lock_guard<std::mutex> lock(mutex_);
    return ids_.size();
  }

 private:
  std::mutex mutex_;
  std::condition_variable cv_;
  std::deque<std::int64_t> ids_;
  bool closed_ = false;
};

// A worker rank's finished runs waiting to be sent, and its first error.
class Outbox {
 public:
  void Add(const RunOutput& out) {
    std::string entry;
    Put<std::uint32_t>(&entry, static_cast<std::uint32_t>(out.timeseries_csv.size()));
    Put<std::uint32_t>(&entry, static_cast<std::uint32_t>(out.diagnostics_csv.size()));
    Put<std::uint32_t>(&entry, out.row.status != "ok" ? 1u : 0u);
    entry.append(out.timeseries_csv).append(out.diagnostics_csv);
    entry.append(
        EncodeJournalRecord(out.row, out.wall_s, out.frozen_blob, out.ltv_windows_blob));
    std::lock_guard<std::mutex> lock(mutex_);
    batch_.append(entry);
  }
  void Fail(const std::string& what) {
    std::lock_guard<std::mutex> lock(mutex_);
    if (error_.empty()) error_ = what;
    failed_ = true;
  }
  std::string TakeBatch() {
    std::lock_guard<std::mutex> lock(mutex_);
    std::string b;
    b.swap(batch_);
    return b;
  }
  bool failed() const { return failed_.load(); }
  std::string error() {
    std::lock_guard<std::mutex> lock(mutex_);
    return error_;
  }

 private:
  std::mutex mutex_;
  std::string batch_, error_;
  std::atomic<bool> failed_{false};
};

CampaignOutcome RunWorker(const Campaign& c, const EngineOptions& options) {
  CampaignOutcome outcome;
  outcome.worker = true;
  std::string buf;
  PollRecv(0, kTagStart, &buf);
  if (buf.size() != 4 || Get<std::int32_t>(buf.data()) == 0) return outcome;  // rank 0 failed

  const int threads = ThreadsOf(options);
  WorkQueue queue;
  Outbox outbox;
  std::atomic<bool> compute_done{false};
  const auto stopping = [&] {
    return (options.stop != nullptr && options.stop->load()) || outbox.failed();
  };
  std::thread compute([&] {
#pragma omp parallel num_threads(threads)
    {
      std::int64_t id = 0;
      while (queue.Pop(&id)) {
        if (stopping()) break;
        try {
          outbox.Add(ExecuteRun(c, DescribeRun(c, id)));
        } catch (const std::exception& e) {
          outbox.Fail(e.what());
        }
      }
    }
    compute_done = true;
  });
  bool requested = false, no_more = false;
  const std::size_t low_water = static_cast<std::size_t>(threads);
  Backoff backoff;
  for (;;) {
    bool busy = false;
    if (stopping() && !no_more) {
      queue.Abort();
      no_more = true;
    }
    if (!no_more && !requested && queue.size() < low_water) {
      Send(0, kTagRequest, Int32Bytes(threads));
      requested = busy = true;
    }
    int from = 0, tag = 0;
    if (requested && TryRecv(0, kTagWork, &buf, &from, &tag)) {
      requested = false;
      busy = true;
      std::vector<std::int64_t> ids;
      for (std::size_t p = 0; p + 8 <= buf.size(); p += 8) ids.push_back(Get<std::int64_t>(buf.data() + p));
      if (ids.empty()) {
        no_more = true;
        queue.Close();
      } else if (!no_more) {
        queue.Add(ids);
      }
    }
    const std::string batch = outbox.TakeBatch();
    if (!batch.empty()) {
      Send(0, kTagRecords, batch);
      busy = true;
    }
    if (compute_done.load() && !requested) break;
    if (busy) {
      backoff.Reset();
    } else {
      backoff.Idle();
    }
  }
  compute.join();
  const std::string last = outbox.TakeBatch();
  if (!last.empty()) Send(0, kTagRecords, last);
  Send(0, kTagDone, outbox.error());
  return outcome;
}

}  // namespace

MpiWorld::MpiWorld(int* argc, char*** argv) {
  int provided = 0;
  MPI_Init_thread(argc, argv, MPI_THREAD_FUNNELED, &provided);
  if (provided < MPI_THREAD_FUNNELED) {
    MPI_Finalize();
    throw std::runtime_error("MPI does not provide MPI_THREAD_FUNNELED");
  }
  MPI_Comm_rank(MPI_COMM_WORLD, &rank_);
  MPI_Comm_size(MPI_COMM_WORLD, &size_);
}

MpiWorld::~MpiWorld() { MPI_Finalize(); }

std::vector<int> MpiWorld::GatherCodes(int code) const {
  std::vector<int> codes(static_cast<std::size_t>(size_));
  MPI_Allgather(&code, 1, MPI_INT, codes.data(), 1, MPI_INT, MPI_COMM_WORLD);
  return codes;
}

void MpiWorld::SendExitCode(int code) const {
  for (int r = 1; r < size_; ++r) Send(r, kTagExit, Int32Bytes(code));
}

int MpiWorld::ReceiveExitCode() const {
  std::string buf;
  PollRecv(0, kTagExit, &buf);
  return buf.size() == 4 ? Get<std::int32_t>(buf.data()) : 2;
}

CampaignOutcome RunCampaignMpi(const Campaign& c, const EngineOptions& options,
                               const MpiWorld& world) {
  const std::vector<int> threads = world.GatherCodes(ThreadsOf(options));
  int world_threads = 0;
  for (int t : threads) world_threads += t;
  if (world.rank() == 0) return RunRank0(c, options, world, world_threads);
  return RunWorker(c, options);
}

}  // namespace icestab
