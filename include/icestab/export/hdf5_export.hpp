// SPDX-License-Identifier: GPL-3.0-or-later
#pragma once
/// @file `icestab export RESULTS --out FILE.h5`: a complete results store as one HDF5 file that
/// opens without icestab (h5py, MATLAB's h5read, h5dump): /runs (runs.csv's columns), /frozen
/// (one row per frozen time and loop, eigenvalues padded to a width with their count) and the
/// manifest as root attributes. The layout is docs/results-format.md, "HDF5 export". Not
/// thread-safe (the HDF5 library of Debian is built without thread safety): one export at a
/// time per process.

#include <cstdint>
#include <filesystem>

namespace icestab {

/// What ExportHdf5 wrote.
struct Hdf5ExportSummary {
  std::int64_t runs = 0;         ///< rows of /runs (the campaign's runs)
  std::int64_t frozen_rows = 0;  ///< rows of /frozen (frozen times × loops of every run)
  int eig_A_width = 0;           ///< eigenvalue slots per row of /frozen: eig_A_re/im (≥ 1)
  int eig_cl_width = 0;          ///< … eig_cl_re/im (≥ 1)
  int eig_true_width = 0;        ///< … eig_true_re/im (≥ 1)
  int manifest_attributes = 0;   ///< root attributes flattened from manifest.json
};

/// Writes the results store `results_dir` to the HDF5 file `out`, through a temporary file
/// OUT.tmp.PID in the same folder that is renamed over `out` once closed and fsync'ed: `out`
/// is either the whole export or as it was. Missing folders of `out` are created.
///
/// Refuses (std::runtime_error naming the store, the file and what is wrong; nothing written)
/// a store that is not complete (manifest.json `complete` false, a shard store), whose runs.csv
/// does not hold exactly the runs 0 … runs_total − 1 once each, or that ResultsReader cannot
/// read (a malformed manifest, runs.csv, frozen.idx, frozen.bin shorter than its index).
/// Throws FileError when `out` cannot be written (and std::runtime_error naming the HDF5 call
/// that failed).
Hdf5ExportSummary ExportHdf5(const std::filesystem::path& results_dir,
                             const std::filesystem::path& out);

}  // namespace icestab
