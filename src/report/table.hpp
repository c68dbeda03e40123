// SPDX-License-Identifier: GPL-3.0-or-later
#pragma once
// The report's one table model: named columns and rows of cells, each cell carrying its exact
// CSV text and its display text, rendered to CSV, Markdown and HTML. A column appears in the
// CSV, in the displayed tables (Markdown and HTML alike), or in both. Private to the report
// library; pure, thread-safe.

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "icestab/common/csv.hpp"

namespace icestab::report {

/// Where a column appears.
enum class Shown { kCsvOnly, kDisplayOnly, kBoth };

struct Column {
  std::string csv_name;  ///< the CSV header name (kCsvOnly, kBoth)
  std::string heading;   ///< the displayed heading, with its unit (kDisplayOnly, kBoth)
  Shown shown = Shown::kBoth;
};

/// One cell: the exact text for the CSV and the text displayed (unescaped).
struct Cell {
  std::string csv;
  std::string display;
  CsvQuoting quoting = CsvQuoting::kWhenNeeded;
};

/// Free text (names, reasons): CSV always quoted, displayed as is.
Cell Text(const std::string& s);
/// An identifier (status, controller, metric, window): bare in the CSV.
Cell Word(const std::string& s);
Cell Integer(std::int64_t v);
/// CSV exact (shortest round trip); displayed with `digits` significant digits, "—" when
/// not finite.
Cell Number(double v, int digits);
/// A fraction: CSV exact, displayed as 100·v with `digits` digits and "%".
Cell Percent(double fraction, int digits);
/// Number(*v) or, absent, an empty CSV cell displayed "—".
Cell Optional(const std::optional<double>& v, int digits);
/// An empty cell.
Cell Empty();
/// A number displayed with `digits` significant digits ("—" when not finite).
std::string Fixed(double v, int digits);

class Table {
 public:
  explicit Table(std::vector<Column> columns);
  /// A CSV-only table with these header names.
  static Table CsvOnly(const std::vector<std::string>& names);
  /// Adds one row. @pre one cell per column (asserted).
  void Add(std::vector<Cell> cells);
  bool empty() const { return rows_.empty(); }

  /// Header and rows of the CSV columns, LF line ends (common/csv.hpp quoting).
  std::string Csv() const;
  /// A pipe table of the displayed columns ("|" in a cell escaped).
  std::string Markdown() const;
  /// <table> of the displayed columns, text HTML-escaped, one row per line.
  std::string Html() const;

 private:
  std::vector<Column> columns_;
  std::vector<std::vector<Cell>> rows_;
};

/// `s` with <, >, & and " escaped.
std::string HtmlEscape(const std::string& s);

}  // namespace icestab::report
