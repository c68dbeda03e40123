// SPDX-License-Identifier: GPL-3.0-or-later
#pragma once
/// @file Validating TOML reader shared by every icestab input file (aircraft, scenario, campaign).
///
/// A TomlDocument parses one file and collects problems; TomlSection reads typed values from
/// one table with their allowed range. Nothing throws while reading: every problem (missing key,
/// wrong type, value out of range, unknown key) is recorded with file:line:column, the key, the
/// value given and what is allowed, and Finish() throws one InputError listing them all.
/// Not thread-safe; used only while loading input, never in a hot path.

#include <cstdint>
#include <filesystem>
#include <limits>
#include <map>
#include <optional>
#include <set>
#include <string>
#include <string_view>
#include <vector>

#include <toml++/toml.h>

#include "icestab/common/input_error.hpp"

namespace icestab {

/// Allowed range of a number, with its unit for messages.
struct NumberRule {
  double min = -std::numeric_limits<double>::infinity();
  double max = std::numeric_limits<double>::infinity();
  bool min_exclusive = false;  ///< true: value must be > min; false: ≥ min
  bool max_exclusive = false;  ///< true: value must be < max; false: ≤ max
  std::string unit;            ///< shown in messages, e.g. "m", "rad"; may be empty

  static NumberRule Any(std::string unit = {});
  static NumberRule Positive(std::string unit = {});     ///< > 0
  static NumberRule NonNegative(std::string unit = {});  ///< ≥ 0
  static NumberRule Negative(std::string unit = {});     ///< < 0
  static NumberRule Closed(double lo, double hi, std::string unit = {});  ///< [lo, hi]

  bool Admits(double v) const;
  std::string Describe() const;  ///< e.g. "a finite number > 0 (kg)"
};

class TomlSection;

/// One parsed TOML file and the problems found in it.
class TomlDocument {
 public:
  /// Parses `path`. A missing/unreadable file or a TOML syntax error throws InputError at once
  /// (nothing else can be checked). `label` is the name used in messages (default: path).
  explicit TomlDocument(const std::filesystem::path& path, std::string label = {});
  TomlDocument(const TomlDocument&) = delete;
  TomlDocument& operator=(const TomlDocument&) = delete;

  TomlSection Root();
  const std::string& label() const { return label_; }
  const std::filesystem::path& path() const { return path_; }

  /// Records a problem at a node's position (or the file start when node is null).
  void AddProblem(const toml::node* node, std::string key, std::string problem,
                  std::string given, std::string allowed);
  bool HasProblems() const { return !problems_.empty(); }

  /// Reports every key that no reader asked for (with a suggestion for likely typos), then
  /// throws InputError if any problem was recorded.
  void Finish();

 private:
  friend class TomlSection;
  void MarkUsed(const std::string& dotted) { used_.insert(dotted); }
  void MarkKnown(const std::string& table, std::string_view key) {
    known_[table].insert(std::string(key));
  }
  void CheckUnknown(const toml::table& table, const std::string& prefix);

  std::filesystem::path path_;
  std::string label_;
  toml::table root_;
  std::vector<InputProblem> problems_;
  std::set<std::string> used_;
  std::map<std::string, std::set<std::string>> known_;  // table path -> keys readers asked for
};

/// A view of one table of a TomlDocument. A section for a missing optional table is "empty":
/// its getters return their defaults (and report required keys as missing).
/// A section may have a fallback: keys absent here are looked up there (scenario-level
/// overrides of file-level defaults).
class TomlSection {
 public:
  TomlSection(TomlDocument* doc, const toml::table* table, std::string path,
              const toml::node* where);

  bool exists() const { return table_ != nullptr; }
  bool Has(std::string_view key) const;
  const std::string& path() const { return path_; }
  TomlDocument& document() const { return *doc_; }

  /// Keys absent here are read from `fallback` instead (chained: fallback may have its own).
  TomlSection WithFallback(const TomlSection& fallback) const;

  /// Required number (integer or float accepted). Problems are recorded; returns NaN then.
  double Number(std::string_view key, const NumberRule& rule);
  /// Optional number with default.
  double Number(std::string_view key, const NumberRule& rule, double default_value);
  /// Required/optional integer within [min, max].
  std::int64_t Integer(std::string_view key, std::int64_t min, std::int64_t max);
  std::int64_t Integer(std::string_view key, std::int64_t min, std::int64_t max,
                       std::int64_t default_value);
  bool Bool(std::string_view key, bool default_value);
  /// Required/optional string; `allowed` (if non-empty) is the closed set of values.
  std::string String(std::string_view key, const std::vector<std::string>& allowed = {});
  std::string String(std::string_view key, const std::vector<std::string>& allowed,
                     const std::string& default_value);
  /// Optional list of numbers (a single number is accepted as a list of one).
  std::optional<std::vector<double>> NumberList(std::string_view key, const NumberRule& rule,
                                                std::size_t min_length = 1);
  /// Sub-table; a missing table gives an empty section (a problem only if `required`).
  TomlSection Table(std::string_view key, bool required = false);
  /// Array of tables ([[key]]); empty when absent (a problem only if `required`).
  std::vector<TomlSection> TableArray(std::string_view key, bool required = false);

  /// The raw node of `key` (here or in the fallback), marked as read; null when absent. For
  /// values of several accepted shapes (a number, a list or a table), parsed by the caller.
  const toml::node* Raw(std::string_view key);
  /// The node of `key` in this table only (no fallback), not marked as read; null when absent.
  const toml::node* Local(std::string_view key) const {
    return table_ != nullptr ? table_->get(key) : nullptr;
  }
  /// Records a problem at `node` for `key` of this section.
  void ProblemAt(const toml::node* node, std::string_view key, std::string problem,
                 std::string given, std::string allowed) const;
  /// The value of a node as written (for messages).
  static std::string Text(const toml::node& node);

  /// Records a problem for `key` of this section (custom cross-field checks).
  void Problem(std::string_view key, std::string problem, std::string given,
               std::string allowed) const;
  /// The value of `key` as written in the file (for messages); empty when absent.
  std::string Given(std::string_view key) const;

 private:
  struct Found {
    const toml::node* node = nullptr;
    const TomlSection* owner = nullptr;
  };
  Found Find(std::string_view key) const;
  std::string Dotted(std::string_view key) const;
  void Missing(std::string_view key, const std::string& allowed) const;
  friend class TomlDocument;

  TomlDocument* doc_;
  const toml::table* table_;
  std::string path_;
  const toml::node* where_;
  std::vector<TomlSection> fallback_;  // zero or one
  bool missing_reported_ = false;      // a required table that is absent: keys not re-reported
};

/// Resolves a path named inside an input file: absolute paths as they are; relative ones
/// against the working directory first, then against the file's folder and each of its
/// ancestors (so "campaigns/aircraft/twin_otter.toml" works from anywhere in the repository).
/// Returns nullopt when nothing exists.
std::optional<std::filesystem::path> ResolveInputPath(const std::string& named,
                                                      const std::filesystem::path& from_file);

}  // namespace icestab
