// SPDX-License-Identifier: GPL-3.0-or-later
#pragma once
/// @file DIR/manifest.json of a results store (docs/results-format.md, "manifest.json"): what
/// campaign, program and runs a store holds, written with nlohmann/json and read back by the
/// engine (resume checks) and ResultsReader.

#include <cstdint>
#include <filesystem>
#include <map>
#include <string>

#include <nlohmann/json.hpp>

#include "icestab/campaign/campaign.hpp"

namespace icestab {

/// A shard of a campaign (`icestab run --shard K/N`, docs/campaign-format.md): the runs whose
/// id ≡ K − 1 (mod N), so that every shard gets a share of every (variant, κ, N) group.
/// Default: not a shard (the whole campaign).
struct ShardSpec {
  int index = 0;  ///< K, 1 ≤ K ≤ N; 0 when not a shard
  int count = 0;  ///< N ≥ 1; 0 when not a shard
  bool active() const { return count > 0; }
  /// Whether run `id` belongs to this shard (every run when not a shard).
  bool Contains(std::int64_t id) const { return !active() || id % count == index - 1; }
  /// How many of the ids 0 … run_count − 1 it holds.
  std::int64_t RunsOf(std::int64_t run_count) const;
  /// "K/N".
  std::string Name() const;
  bool operator==(const ShardSpec&) const = default;
};

/// The manifest's "ltv_windows": the format of ltv_windows.bin and ltv_windows.idx, written
/// when the campaign has the time-varying analysis (docs/results-format.md, "Window series").
inline constexpr const char* kLtvWindowsFormat = "icestab-ltv-windows-1";

/// Run-level counts for the manifest.
struct StoreCounts {
  std::int64_t total = 0;
  std::int64_t done = 0;
  std::map<std::string, std::int64_t> status_counts;
};

/// Writes DIR/manifest.json (atomically). `counts` are over the store; a shard store's manifest
/// also has, last, a "shard" object (index, count, runs_total and runs_done of the shard, and
/// complete), and its top-level runs_total and complete remain the whole campaign's. Throws
/// FileError when it cannot.
void WriteManifest(const std::filesystem::path& dir, const Campaign& c, const StoreCounts& counts,
                   const std::string& started_utc, const std::string& finished_utc,
                   const ShardSpec& shard = {});

/// One entry of the manifest's "variants": the variant's name, controller, resolved flight and
/// controller settings, its first run id, κ values and steps.
nlohmann::ordered_json VariantManifest(const CampaignVariant& v, std::int64_t first_run_id);

/// What readers take from a manifest.
struct ManifestSummary {
  std::int64_t runs_total = 0;
  std::int64_t runs_done = 0;
  bool complete = false;
  std::uint64_t campaign_hash = 0;  ///< campaign_fnv1a64
  std::string git_commit;           ///< of the icestab that made the runs
  std::string started_utc;
  ShardSpec shard;                  ///< not active() unless the store is a shard
  /// "status_counts": runs done per runs.csv status (entries of 0 dropped); they add up to
  /// runs_done (checked here; against runs.csv's rows by ResultsReader).
  std::map<std::string, std::int64_t> status_counts;
  /// "ltv_windows" (kLtvWindowsFormat); empty for a store without the time-varying analysis
  /// or written before the window series were kept.
  std::string ltv_windows_format;
};

/// Reads DIR/manifest.json. Throws FileError when it cannot be read (missing() when there is
/// none), std::runtime_error naming the file when it is not JSON, lacks a key or its counts are
/// impossible (docs/results-format.md, "The store's guarantees").
ManifestSummary ReadManifest(const std::filesystem::path& dir);

/// A campaign hash as the manifest writes it (campaign_fnv1a64): 16 lower-case hex digits.
std::string HashHex(std::uint64_t hash);

/// UTC now as ISO 8601 "YYYY-MM-DDTHH:MM:SSZ".
std::string UtcNow();

}  // namespace icestab
