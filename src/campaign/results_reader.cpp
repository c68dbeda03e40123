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
  // A store whose first session has not finalized yet has a manifest but no runs.csv.
  if (fs::exists(dir / "runs.csv")) runs_ = ReadRunRows(CsvTable::Read(dir / "runs.csv"));
  ltv_windows_format_ = manifest.ltv_windows_format;
  if (has_ltv_windows()) OpenLtvWindows();
  if (!fs::exists(dir / "frozen.idx")) return;
  const CsvTable index = CsvTable::Read(dir / "frozen.idx");
  const std::size_t id = index.Column("run_id"), offset = index.Column("offset"),
                    bytes = index.Column("bytes");
  for (std::size_t r = 0; r < index.records().size(); ++r) {
    frozen_index_[CsvInteger(index, r, id)] = {
        static_cast<std::uint64_t>(CsvInteger(index, r, offset)),
        static_cast<std::uint64_t>(CsvInteger(index, r, bytes))};
  }
}

std::vector<FrozenEntry> ResultsReader::Frozen(std::int64_t run_id) const {
  const auto it = frozen_index_.find(run_id);
  if (it == frozen_index_.end()) return {};
  const PositionalFile file(dir_ / "frozen.bin");
  std::string blob;
  if (!file.Read(it->second.first, static_cast<std::size_t>(it->second.second), &blob)) {
    throw std::runtime_error((dir_ / "frozen.bin").string() + ": run " + std::to_string(run_id) +
                             "'s records (" + std::to_string(it->second.second) +
                             " bytes at offset " + std::to_string(it->second.first) +
                             ") cannot be read");
  }
  std::vector<FrozenEntry> entries = DecodeFrozen(blob);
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
