// SPDX-License-Identifier: GPL-3.0-or-later
#pragma once
/// @file The results store of a campaign (docs/results-format.md): the crash-safe journal
/// every finished run is appended to (journal.hpp), and the canonical files made from it —
/// runs.csv (run_row.hpp), timings.csv, frozen.bin + frozen.idx (frozen_format.hpp),
/// manifest.json (manifest.hpp) — read back through ResultsReader (results_reader.hpp). This
/// header brings in all of them.
///
/// The canonical files are rewritten from the journal, sorted by run id, through temporary
/// files and rename, so they are identical whatever the thread count or interruptions.

#include <filesystem>
#include <string>

#include "icestab/campaign/campaign.hpp"
#include "icestab/campaign/frozen_format.hpp"
#include "icestab/campaign/journal.hpp"
#include "icestab/campaign/manifest.hpp"
#include "icestab/campaign/results_reader.hpp"
#include "icestab/campaign/run_row.hpp"

namespace icestab {

/// Everything one run produces.
struct RunOutput {
  RunRow row;
  double wall_s = 0.0;
  std::string frozen_blob;     ///< the run's frozen records, binary (frozen.bin format)
  std::string timeseries_csv;  ///< empty unless recorded
  std::string diagnostics_csv;  ///< AN-NDI's an_ndi.csv rows when the time series is recorded
};

/// Rewrites runs.csv, timings.csv, frozen.bin and frozen.idx from the journal (sorted by run
/// id; a run journaled twice kept once) and the manifest, each atomically; returns the counts
/// written to the manifest. Throws FileError on I/O failure.
StoreCounts FinalizeStore(const std::filesystem::path& dir, const Campaign& c,
                          const std::string& started_utc, const std::string& finished_utc);

}  // namespace icestab
