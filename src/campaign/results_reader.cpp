// SPDX-License-Identifier: GPL-3.0-or-later
#include "icestab/campaign/results_reader.hpp"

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

ResultsReader ResultsReader::TrueLoop() const {
  ResultsReader r = *this;
  r.loop_ = FrozenLoop::kTrue;
  return r;
}

}  // namespace icestab
