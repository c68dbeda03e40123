// SPDX-License-Identifier: GPL-3.0-or-later
#pragma once
/// @file CSV as every icestab table writes and reads it (docs/results-format.md, "CSV"):
/// comma-separated, one header row, LF line ends. A cell is quoted when it holds a comma, a
/// quote, CR or LF (free-text cells — names, messages, reasons — always), a quote inside is
/// doubled, and CR/LF stay inside the quotes. The reader takes any such file (RFC 4180,
/// records may span lines) and finds columns by header name. Pure functions; thread-safe.

#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

namespace icestab {

/// How a text cell is written: quoted only when it must be, or always (free text).
enum class CsvQuoting { kWhenNeeded, kAlways };

/// Appends `text` as one CSV cell (no separator) to *out.
void AppendCsvCell(std::string_view text, CsvQuoting quoting, std::string* out);
/// `text` as one CSV cell.
std::string CsvCell(std::string_view text, CsvQuoting quoting = CsvQuoting::kWhenNeeded);

/// A CSV file parsed into its header and records (cells unquoted).
class CsvTable {
 public:
  /// Parses `text`; `source` (a path) names the file in error messages. Empty lines are
  /// skipped; a record with a different number of cells than the header, or an unterminated
  /// quote, throws std::runtime_error "SOURCE: record R (line L): ...".
  CsvTable(std::string_view text, std::string source);
  /// Reads and parses `path` (ReadFile: FileError when it cannot be read).
  static CsvTable Read(const std::filesystem::path& path);

  const std::vector<std::string>& header() const { return header_; }
  const std::vector<std::vector<std::string>>& records() const { return records_; }
  const std::string& source() const { return source_; }
  /// The index of column `name`; throws std::runtime_error "SOURCE: no column 'NAME' (columns:
  /// ...)" when the header lacks it.
  std::size_t Column(std::string_view name) const;
  /// The line (1-based) where record `r` starts, for messages.
  int LineOf(std::size_t r) const { return lines_[r]; }

 private:
  std::string source_;
  std::vector<std::string> header_;
  std::vector<std::vector<std::string>> records_;
  std::vector<int> lines_;
};

/// Cell conversions for readers: the whole cell must be the number (FormatExact's "nan",
/// "inf", "-inf" included). Throw std::runtime_error "SOURCE: record R (line L), column 'NAME':
/// 'CELL' is not an integer / a number".
std::int64_t CsvInteger(const CsvTable& t, std::size_t record, std::size_t column);
double CsvNumber(const CsvTable& t, std::size_t record, std::size_t column);

}  // namespace icestab
