// SPDX-License-Identifier: GPL-3.0-or-later
#pragma once
/// @file The reader every consumer of a results directory uses (the report, the analyses, the
/// tests): the manifest's counts, the runs.csv rows and each run's frozen records. A partial
/// store reads the same way, with complete() false.

#include <cstdint>
#include <filesystem>
#include <map>
#include <utility>
#include <vector>

#include "icestab/campaign/frozen_format.hpp"
#include "icestab/campaign/run_row.hpp"

namespace icestab {

class ResultsReader {
 public:
  /// Opens DIR: reads manifest.json, runs.csv (by column name) and frozen.idx. Throws
  /// std::runtime_error "DIR is not an icestab results directory (no manifest.json)" when there
  /// is no manifest, and an error naming the file when one is unreadable or malformed.
  explicit ResultsReader(const std::filesystem::path& dir);
  std::int64_t total_runs() const { return total_; }
  bool complete() const { return complete_; }
  std::uint64_t campaign_hash() const { return hash_; }
  const std::vector<RunRow>& runs() const { return runs_; }
  /// The frozen records of one run (empty if none recorded). Throws std::runtime_error when
  /// frozen.bin is shorter than its index says.
  std::vector<FrozenEntry> Frozen(std::int64_t run_id) const;

 private:
  std::filesystem::path dir_;
  std::int64_t total_ = 0;
  bool complete_ = false;
  std::uint64_t hash_ = 0;
  std::vector<RunRow> runs_;
  std::map<std::int64_t, std::pair<std::uint64_t, std::uint64_t>> frozen_index_;
};

}  // namespace icestab
