// SPDX-License-Identifier: GPL-3.0-or-later
#include "icestab/campaign/results_reader.hpp"

#include <algorithm>
#include <stdexcept>

#include "icestab/campaign/manifest.hpp"
#include "icestab/common/csv.hpp"
#include "icestab/common/io.hpp"

namespace icestab {

namespace fs = std::filesystem;

ResultsReader::ResultsReader(const fs::path& dir) : dir_(dir) {
  ManifestSummary manifest;
  try {
    manifest = ReadManifest(dir);
  } catch (const FileError& e) {
    if (!e.missing()) throw;
    throw std::runtime_error(dir.string() + " is not an icestab results directory (no "
                             "manifest.json)");
  }
  total_ = manifest.runs_total;
  complete_ = manifest.complete;
  hash_ = manifest.campaign_hash;
  shard_ = manifest.shard;
  ReadRuns(manifest);
  ltv_windows_format_ = manifest.ltv_windows_format;
  if (has_ltv_windows()) OpenLtvWindows();
  OpenFrozen();
}

void ResultsReader::ReadRuns(const ManifestSummary& manifest) {
  const fs::path path = dir_ / "runs.csv", manifest_path = dir_ / "manifest.json";
  // A store whose first session has not finalized yet has a manifest but no runs.csv (and
  // then no run done by its manifest's count).
  if (!fs::exists(path)) {
    if (manifest.runs_done == 0) return;
    throw std::runtime_error(path.string() + " is missing, but " + manifest_path.string() +
                             " says " + std::to_string(manifest.runs_done) +
                             " runs are done (a store killed before it was finalized: "
                             "icestab run --resume rewrites it from journal.bin)");
  }
  const CsvTable table = CsvTable::Read(path);
  if (table.header().empty()) {
    throw std::runtime_error(path.string() + " is empty (not even its header), but " +
                             manifest_path.string() + " says " +
                             std::to_string(manifest.runs_done) + " runs are done");
  }
  runs_ = ReadRunRows(table);
  // The writer sorts the rows by run id and keeps one per id (results_store.cpp).
  std::int64_t previous = -1;
  for (std::size_t r = 0; r < runs_.size(); ++r) {
    const std::int64_t id = runs_[r].run_id;
    const std::string where = path.string() + " row " + std::to_string(r + 1) + " (line " +
                              std::to_string(table.LineOf(r)) + ")";
    if (id < 0 || id >= total_ || (shard_.active() && !shard_.Contains(id))) {
      throw std::runtime_error(
          where + ": run " + std::to_string(id) + " is not a run of " +
          (shard_.active() ? "shard " + shard_.Name() + " of " : std::string()) +
          "this campaign (manifest.json: runs_total " + std::to_string(total_) + ")");
    }
    if (id == previous) {
      throw std::runtime_error(where + ": run " + std::to_string(id) +
                               " again (a duplicated row)");
    }
    if (id < previous) {
      throw std::runtime_error(where + ": run " + std::to_string(id) + " after run " +
                               std::to_string(previous) + " (the rows are not in run id order)");
    }
    previous = id;
  }
  if (static_cast<std::int64_t>(runs_.size()) != manifest.runs_done) {
    throw std::runtime_error(path.string() + " has " + std::to_string(runs_.size()) +
                             " rows, but " + manifest_path.string() + " says " +
                             std::to_string(manifest.runs_done) + " runs are done");
  }
  // The runs per status, as the writer counted them from the same rows (results_store.cpp).
  std::map<std::string, std::int64_t> statuses;
  for (const RunRow& r : runs_) ++statuses[r.status];
  if (statuses != manifest.status_counts) {
    const auto list = [](const std::map<std::string, std::int64_t>& counts) {
      std::string out;
      for (const auto& [status, n] : counts) {
        out += (out.empty() ? "" : ", ") + status + " " + std::to_string(n);
      }
      return out.empty() ? std::string("none") : out;
    };
    throw std::runtime_error(manifest_path.string() + ": status_counts say " +
                             list(manifest.status_counts) + ", but " + path.string() + " has " +
                             list(statuses) + " (the files disagree)");
  }
}

void ResultsReader::OpenFrozen() {
  const fs::path idx = dir_ / "frozen.idx", bin = dir_ / "frozen.bin";
  if (!fs::exists(idx)) {
    if (runs_.empty()) return;  // not finalized yet: no runs, no index
    throw std::runtime_error(idx.string() + " is missing, but " + (dir_ / "runs.csv").string() +
                             " has " + std::to_string(runs_.size()) + " runs");
  }
  const CsvTable index = CsvTable::Read(idx);
  const std::size_t id = index.Column("run_id"), offset = index.Column("offset"),
                    bytes = index.Column("bytes");
  const bool has_bin = fs::exists(bin);
  std::error_code ec;
  const std::uint64_t size = has_bin ? fs::file_size(bin, ec) : 0;
  if (ec) throw std::runtime_error("cannot read " + bin.string() + ": " + ec.message());
  if (!has_bin && !index.records().empty()) {
    throw std::runtime_error(bin.string() + " is missing, but " + idx.string() + " indexes " +
                             std::to_string(index.records().size()) + " runs' records");
  }
  // The index as the writer makes it: runs of runs.csv in increasing id order, each run's
  // records contiguous from offset 0, together frozen.bin byte for byte.
  std::uint64_t next = 0;
  std::int64_t previous = -1;
  for (std::size_t r = 0; r < index.records().size(); ++r) {
    const std::int64_t run = CsvInteger(index, r, id);
    const std::int64_t off = CsvInteger(index, r, offset), n = CsvInteger(index, r, bytes);
    const std::string where = idx.string() + " row " + std::to_string(r + 1) + " (run " +
                              std::to_string(run) + ")";
    if (run <= previous) {
      throw std::runtime_error(where + ": runs not in increasing id order");
    }
    const auto row = std::lower_bound(
        runs_.begin(), runs_.end(), run,
        [](const RunRow& a, std::int64_t value) { return a.run_id < value; });
    const bool in_runs = row != runs_.end() && row->run_id == run;
    if (!in_runs) {
      throw std::runtime_error(where + ": run " + std::to_string(run) + " is not in " +
                               (dir_ / "runs.csv").string());
    }
    if (off < 0 || static_cast<std::uint64_t>(off) != next) {
      throw std::runtime_error(where + ": offset " + std::to_string(off) +
                               ", the records before it end at " + std::to_string(next));
    }
    if (n <= 0 || static_cast<std::uint64_t>(n) > size - next) {
      throw std::runtime_error(where + ": " + std::to_string(n) + " bytes at offset " +
                               std::to_string(off) + ", but " + bin.string() + " is " +
                               std::to_string(size) + " bytes" +
                               (n <= 0 ? " (a run's records are at least one record)"
                                       : " (past its end)"));
    }
    frozen_index_[run] = {next, static_cast<std::uint64_t>(n)};
    next += static_cast<std::uint64_t>(n);
    previous = run;
  }
  if (size != next) {
    throw std::runtime_error(bin.string() + " is " + std::to_string(size) + " bytes, but " +
                             idx.string() + " indexes " + std::to_string(next) +
                             " (not of this index)");
  }
}

std::vector<FrozenEntry> ResultsReader::Frozen(std::int64_t run_id) const {
  const auto it = frozen_index_.find(run_id);
  if (it == frozen_index_.end()) return {};
  const fs::path bin = dir_ / "frozen.bin";
  const PositionalFile file(bin);
  std::string blob;
  const std::string what = "run " + std::to_string(run_id) + "'s records (" +
                           std::to_string(it->second.second) + " bytes at offset " +
                           std::to_string(it->second.first) + ")";
  if (!file.ok() ||
      !file.Read(it->second.first, static_cast<std::size_t>(it->second.second), &blob)) {
    throw std::runtime_error(bin.string() + ": " + what + " cannot be read");
  }
  std::vector<FrozenEntry> entries = DecodeFrozen(blob, bin.string(), what);
  if (loop_ == FrozenLoop::kTrue) {
    for (FrozenEntry& e : entries) {
      e.closed_abscissa = e.true_cl_abscissa;
      e.certificate_margin = e.true_certificate_margin;
      e.eig_closed = std::move(e.eig_true);
      e.eig_true.clear();
      e.eig_plant.clear();
    }
  }
  return entries;
}

void ResultsReader::OpenLtvWindows() {
  const fs::path manifest = dir_ / "manifest.json", idx = dir_ / "ltv_windows.idx",
                 bin = dir_ / "ltv_windows.bin";
  if (ltv_windows_format_ != kLtvWindowsFormat) {
    throw std::runtime_error(manifest.string() + ": \"ltv_windows\" is \"" + ltv_windows_format_ +
                             "\"; this icestab reads \"" + kLtvWindowsFormat + "\"");
  }
  std::vector<std::int64_t> analysed;  // runs.csv's runs with the analysis, in id order
  for (const RunRow& r : runs_) {
    if (!r.ltv_certified.empty()) analysed.push_back(r.run_id);
  }
  std::sort(analysed.begin(), analysed.end());
  if (!fs::exists(idx) || !fs::exists(bin)) {
    if (analysed.empty()) return;  // no run with the analysis finished yet: no series
    throw std::runtime_error((fs::exists(idx) ? bin : idx).string() + " is missing, but " +
                             std::to_string(analysed.size()) + " runs of " +
                             (dir_ / "runs.csv").string() +
                             " have the time-varying analysis (its manifest names " +
                             kLtvWindowsFormat + ")");
  }
  const CsvTable index = CsvTable::Read(idx);
  const std::size_t id = index.Column("run_id"), offset = index.Column("offset"),
                    bytes = index.Column("bytes");
  std::uint64_t next = 0;
  std::int64_t previous = -1;
  for (std::size_t r = 0; r < index.records().size(); ++r) {
    const std::int64_t run = CsvInteger(index, r, id);
    const std::int64_t off = CsvInteger(index, r, offset), n = CsvInteger(index, r, bytes);
    const std::string where = idx.string() + " row " + std::to_string(r + 1) + " (run " +
                              std::to_string(run) + ")";
    if (run <= previous) {
      throw std::runtime_error(where + ": runs not in increasing id order");
    }
    if (off < 0 || static_cast<std::uint64_t>(off) != next) {
      throw std::runtime_error(where + ": offset " + std::to_string(off) + ", the series before " +
                               "it end at " + std::to_string(next));
    }
    if (n < static_cast<std::int64_t>(LtvWindowsBytes(0)) ||
        (n - static_cast<std::int64_t>(LtvWindowsBytes(0))) % 16 != 0) {
      throw std::runtime_error(where + ": " + std::to_string(n) +
                               " bytes is not a series (8 + 16 per window)");
    }
    ltv_windows_index_[run] = {next, static_cast<std::uint64_t>(n)};
    next += static_cast<std::uint64_t>(n);
    previous = run;
  }
  std::error_code ec;
  const std::uintmax_t size = fs::file_size(bin, ec);
  if (ec) throw std::runtime_error("cannot read " + bin.string() + ": " + ec.message());
  if (size != next) {
    throw std::runtime_error(bin.string() + " is " + std::to_string(size) + " bytes, but " +
                             idx.string() + " indexes " + std::to_string(next) +
                             " (truncated or not of this index)");
  }
  for (const std::int64_t run : analysed) {
    if (ltv_windows_index_.count(run) == 0) {
      throw std::runtime_error(idx.string() + " has no series for run " + std::to_string(run) +
                               ", which has the time-varying analysis in " +
                               (dir_ / "runs.csv").string());
    }
  }
  if (ltv_windows_index_.size() != analysed.size()) {
    for (const auto& [run, where] : ltv_windows_index_) {
      if (!std::binary_search(analysed.begin(), analysed.end(), run)) {
        throw std::runtime_error(idx.string() + " has a series for run " + std::to_string(run) +
                                 ", which has no time-varying analysis in " +
                                 (dir_ / "runs.csv").string());
      }
    }
  }
}

std::optional<std::vector<LtvWindow>> ResultsReader::LtvWindows(std::int64_t run_id) const {
  const auto it = ltv_windows_index_.find(run_id);
  if (it == ltv_windows_index_.end()) return std::nullopt;
  const fs::path bin = dir_ / "ltv_windows.bin";
  const PositionalFile file(bin);
  std::string blob;
  const std::string what = "run " + std::to_string(run_id) + "'s series (" +
                           std::to_string(it->second.second) + " bytes at offset " +
                           std::to_string(it->second.first) + ")";
  if (!file.ok() ||
      !file.Read(it->second.first, static_cast<std::size_t>(it->second.second), &blob)) {
    throw std::runtime_error(bin.string() + ": " + what + " cannot be read");
  }
  return DecodeLtvWindows(blob, bin.string(), what);
}

ResultsReader ResultsReader::TrueLoop() const {
  ResultsReader r = *this;
  r.loop_ = FrozenLoop::kTrue;
  return r;
}

}  // namespace icestab
