// SPDX-License-Identifier: GPL-3.0-or-later
#pragma once
/// @file The results store of a campaign (docs/results-format.md): the crash-safe journal every finished run is appended to, the canonical files
/// made from it (runs.csv, timings.csv, frozen.bin + frozen.idx, manifest.json), and the one
/// reader API that the report and the tests use.
///
/// Crash safety: a run's records are appended to journal.bin as one record with a CRC-32 of its
/// payload; `kill -9` at any moment loses at most the runs in flight, and a torn final record is
/// detected by its length or CRC and cut off on resume. The canonical files are rewritten from
/// the journal, sorted by run id, through temporary files and rename, so they are identical
/// whatever the thread count or interruptions.

#include <complex>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <map>
#include <string>
#include <vector>

#include "icestab/campaign/campaign.hpp"
#include "icestab/sim/metrics.hpp"

namespace icestab {

/// One row of runs.csv.
struct RunRow {
  std::int64_t run_id = 0;
  int ic_index = 0;
  std::string variant;
  double kappa = 0.0;
  int steps = 0;
  IcDelta delta{};
  std::string status;
  std::string message;
  double cost_J = 0.0;
  double cost_lqr = 0.0;
  double lambda_min = 0.0;
  double lambda_max = 0.0;
  double max_cl_abscissa = 0.0;
  double min_certificate_margin = 0.0;
  double max_abs_h_err_m = 0.0;
  double max_abs_u_err_mps = 0.0;
  double settling_time_s = 0.0;
  int saturated_steps = 0;
  int n_redesigns = 0;
  /// The controller ("open_loop", "ars_lqr", "an_ndi"). The ARS-LQR-only columns (cost_lqr,
  /// lambda_min/max, max_cl_abscissa, min_certificate_margin) are NaN for the others.
  std::string controller;
  ComparisonMetrics metrics;     ///< sim/metrics.hpp
  double max_weight_norm = 0.0;  ///< AN-NDI's max ‖Ŵ_i‖; NaN for the others
  /// ARS-LQR with simulation.coupled_spectrum: max coupled closed-loop abscissa; else NaN
  double max_coupled_abscissa = 0.0;
};

/// The header and one row of runs.csv (numbers exact, message CSV-quoted).
std::string RunsCsvHeader();
std::string FormatRunRow(const RunRow& row);
/// Parses one row written by FormatRunRow; false when malformed.
bool ParseRunRow(const std::string& line, RunRow* row);

/// One frozen-time record as stored in frozen.bin (docs/results-format.md).
struct FrozenEntry {
  double t = 0.0;
  int loop = 0;
  int care_status = 0;   ///< CareStatus as an integer
  int care_path = 0;     ///< CarePath as an integer
  double lambda = 0.0;
  double closed_abscissa = 0.0;
  double certificate_margin = 0.0;
  double care_residual = 0.0;
  /// Eigenvalues (float precision) of the loop plant A_i and of Ā_i − B̄_iK̄_i; empty when
  /// the campaign records abscissas only.
  std::vector<std::complex<float>> eig_plant;
  std::vector<std::complex<float>> eig_closed;
};

/// Everything one run produces.
struct RunOutput {
  RunRow row;
  double wall_s = 0.0;
  std::string frozen_blob;     ///< the run's frozen records, binary (frozen.bin format)
  std::string timeseries_csv;  ///< empty unless recorded
  std::string diagnostics_csv;  ///< AN-NDI's an_ndi.csv rows when the time series is recorded
};

/// Appends a run's frozen-time records in frozen.bin format (nothing for kNone; abscissas
/// without eigenvalues for kAbscissa).
void EncodeFrozen(const std::vector<FrozenRecord>& frozen, FrozenRecording mode,
                  std::string* out);

/// Appends run records to DIR/journal.bin. Not thread-safe: callers serialize Append.
class JournalWriter {
 public:
  /// Opens (creating) the journal for appending. Throws std::runtime_error with the path and
  /// the system's reason when it cannot.
  explicit JournalWriter(const std::filesystem::path& dir);
  ~JournalWriter();
  JournalWriter(const JournalWriter&) = delete;
  JournalWriter& operator=(const JournalWriter&) = delete;
  /// Appends one run (one write of one record). Throws std::runtime_error on I/O failure
  /// (disk full is reported as such).
  void Append(const RunOutput& out);
  /// fsync.
  void Sync();

 private:
  int fd_ = -1;
  std::filesystem::path path_;
  std::string buffer_;
};

/// What a journal holds: the valid records (in file order) and whether a torn tail was cut.
struct JournalScan {
  struct Entry {
    std::int64_t run_id;
    std::uint64_t offset;  ///< of the payload
    std::uint32_t row_len, timing_len, frozen_len;
  };
  std::vector<Entry> entries;
  std::uint64_t valid_bytes = 0;
  std::uint64_t file_bytes = 0;
  bool torn_tail = false;
};
/// Reads DIR/journal.bin and, if `truncate_torn`, cuts a torn tail off the file.
JournalScan ScanJournal(const std::filesystem::path& dir, bool truncate_torn);

/// Run-level counts for the manifest.
struct StoreCounts {
  std::int64_t total = 0;
  std::int64_t done = 0;
  std::map<std::string, std::int64_t> status_counts;
};

/// Rewrites runs.csv, timings.csv, frozen.bin and frozen.idx from the journal (sorted by run
/// id) and the manifest, each atomically. `complete` marks whether every run is done.
StoreCounts FinalizeStore(const std::filesystem::path& dir, const Campaign& c,
                          const std::string& started_utc, const std::string& finished_utc);

/// Writes DIR/manifest.json (atomically).
void WriteManifest(const std::filesystem::path& dir, const Campaign& c, const StoreCounts& counts,
                   const std::string& started_utc, const std::string& finished_utc);

/// The reader every consumer of a results directory uses.
class ResultsReader {
 public:
  /// Opens DIR (reads manifest.json and runs.csv). Throws std::runtime_error when the folder is
  /// not a results directory.
  explicit ResultsReader(const std::filesystem::path& dir);
  std::int64_t total_runs() const { return total_; }
  bool complete() const { return complete_; }
  std::uint64_t campaign_hash() const { return hash_; }
  const std::vector<RunRow>& runs() const { return runs_; }
  /// The frozen records of one run (empty if none recorded).
  std::vector<FrozenEntry> Frozen(std::int64_t run_id) const;

 private:
  std::filesystem::path dir_;
  std::int64_t total_ = 0;
  bool complete_ = false;
  std::uint64_t hash_ = 0;
  std::vector<RunRow> runs_;
  std::map<std::int64_t, std::pair<std::uint64_t, std::uint64_t>> frozen_index_;
};

/// Decodes a frozen blob (the run's records in frozen.bin format).
std::vector<FrozenEntry> DecodeFrozen(const std::string& blob);

/// UTC now as ISO 8601 "YYYY-MM-DDTHH:MM:SSZ".
std::string UtcNow();

}  // namespace icestab
