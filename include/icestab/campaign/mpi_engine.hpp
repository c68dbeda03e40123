// SPDX-License-Identifier: GPL-3.0-or-later
#pragma once
/// @file A campaign over the ranks of an MPI job (`mpirun -n P icestab run CAMPAIGN`), built
/// when CMake finds MPI (option ICESTAB_MPI; ICESTAB_HAVE_MPI is then defined). Rank 0 opens
/// the one results store, hands out chunks of pending run ids on request (chunks shrink as the
/// campaign ends, so ranks of unequal speed finish together), runs its own share on its
/// threads, and journals every finished run — its own and those the other ranks send it — so
/// the store, --resume and the report are those of one process (docs/results-format.md). The
/// other ranks run their chunks on their threads and send each finished run to rank 0 as its
/// encoded journal record (with its time series): they write nothing.
///
/// MPI is called from each rank's main thread only (MPI_THREAD_FUNNELED); the OpenMP threads
/// run the flights. Waiting ranks poll with short sleeps instead of MPI's busy waits, so that a
/// coordinating rank does not take a core from the flights.

#if ICESTAB_HAVE_MPI

#include <vector>

#include "icestab/campaign/engine.hpp"

namespace icestab {

/// MPI_Init_thread (FUNNELED) and MPI_Finalize around one process's life. One per process.
class MpiWorld {
 public:
  /// Throws std::runtime_error when MPI cannot give MPI_THREAD_FUNNELED.
  MpiWorld(int* argc, char*** argv);
  ~MpiWorld();
  MpiWorld(const MpiWorld&) = delete;
  MpiWorld& operator=(const MpiWorld&) = delete;
  int rank() const { return rank_; }
  int size() const { return size_; }
  /// Every rank's `code`, indexed by rank (collective: every rank calls it).
  std::vector<int> GatherCodes(int code) const;
  /// Rank 0: tells every other rank the job's exit code (after the store and report are
  /// written). Other ranks: waits for it (polling) and returns it.
  void SendExitCode(int code) const;
  int ReceiveExitCode() const;

 private:
  int rank_ = 0;
  int size_ = 1;
};

/// Runs (or resumes) the campaign over the world's ranks, each with options.threads threads
/// (0: all cores). options.out, resume, shard, stop, stop_after and progress act on rank 0,
/// where the store is; options.stop also stops another rank's share (its runs in flight are
/// sent, the rest stay pending). Rank 0 returns RunCampaign's outcome with ranks and its
/// ingest counters; other ranks return {worker = true}. Throws on rank 0 what RunCampaign
/// throws (a store that cannot be used: the other ranks are told and return at once), and the
/// first error of any rank's run (as RunCampaign: after every rank has stopped).
CampaignOutcome RunCampaignMpi(const Campaign& c, const EngineOptions& options,
                               const MpiWorld& world);

}  // namespace icestab

#endif  // ICESTAB_HAVE_MPI
