// SPDX-License-Identifier: GPL-3.0-or-later
#include "table.hpp"

#include <cassert>
#include <cmath>
#include <cstdio>
#include <utility>

#include "icestab/common/text.hpp"

namespace icestab::report {
namespace {

bool InCsv(const Column& c) { return c.shown != Shown::kDisplayOnly; }
bool Displayed(const Column& c) { return c.shown != Shown::kCsvOnly; }

std::string MarkdownEscape(const std::string& s) {
  std::string o;
  for (const char c : s) {
    if (c == '|') o += '\\';
    o += c == '\n' ? ' ' : c;
  }
  return o;
}

}  // namespace

std::string Fixed(double v, int digits) {
  if (!std::isfinite(v)) return "—";
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*g", digits, v);
  return buf;
}

std::string HtmlEscape(const std::string& s) {
  std::string o;
  for (const char c : s) {
    switch (c) {
      case '<': o += "&lt;"; break;
      case '>': o += "&gt;"; break;
      case '&': o += "&amp;"; break;
      case '"': o += "&quot;"; break;
      default: o += c;
    }
  }
  return o;
}

Cell Text(const std::string& s) { return {s, s, CsvQuoting::kAlways}; }
Cell Word(const std::string& s) { return {s, s, CsvQuoting::kWhenNeeded}; }
Cell Integer(std::int64_t v) {
  std::string s = std::to_string(v);
  return {s, s};
}
Cell Number(double v, int digits) { return {FormatExact(v), Fixed(v, digits)}; }
Cell Percent(double fraction, int digits) {
  return {FormatExact(fraction), Fixed(100 * fraction, digits) + "%"};
}
Cell Optional(const std::optional<double>& v, int digits) {
  return v ? Number(*v, digits) : Cell{"", "—"};
}
Cell Empty() { return {}; }

Table::Table(std::vector<Column> columns) : columns_(std::move(columns)) {}

Table Table::CsvOnly(const std::vector<std::string>& names) {
  std::vector<Column> columns;
  for (const std::string& n : names) columns.push_back({n, "", Shown::kCsvOnly});
  return Table(std::move(columns));
}

void Table::Add(std::vector<Cell> cells) {
  assert(cells.size() == columns_.size());
  rows_.push_back(std::move(cells));
}

std::string Table::Csv() const {
  std::string out;
  bool first = true;
  for (const Column& c : columns_) {
    if (!InCsv(c)) continue;
    if (!first) out += ',';
    AppendCsvCell(c.csv_name, CsvQuoting::kWhenNeeded, &out);
    first = false;
  }
  out += '\n';
  for (const std::vector<Cell>& row : rows_) {
    first = true;
    for (std::size_t j = 0; j < columns_.size(); ++j) {
      if (!InCsv(columns_[j])) continue;
      if (!first) out += ',';
      AppendCsvCell(row[j].csv, row[j].quoting, &out);
      first = false;
    }
    out += '\n';
  }
  return out;
}

std::string Table::Markdown() const {
  std::string head = "|", rule = "|";
  for (const Column& c : columns_) {
    if (!Displayed(c)) continue;
    head += " " + MarkdownEscape(c.heading) + " |";
    rule += "---|";
  }
  std::string out = head + "\n" + rule + "\n";
  for (const std::vector<Cell>& row : rows_) {
    out += "|";
    for (std::size_t j = 0; j < columns_.size(); ++j) {
      if (Displayed(columns_[j])) out += " " + MarkdownEscape(row[j].display) + " |";
    }
    out += "\n";
  }
  return out;
}

std::string Table::Html() const {
  std::string out = "<table><tr>";
  for (const Column& c : columns_) {
    if (Displayed(c)) out += "<th>" + HtmlEscape(c.heading) + "</th>";
  }
  out += "</tr>\n";
  for (const std::vector<Cell>& row : rows_) {
    out += "<tr>";
    for (std::size_t j = 0; j < columns_.size(); ++j) {
      if (Displayed(columns_[j])) out += "<td>" + HtmlEscape(row[j].display) + "</td>";
    }
    out += "</tr>\n";
  }
  return out + "</table>\n";
}

}  // namespace icestab::report
