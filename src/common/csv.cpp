// SPDX-License-Identifier: GPL-3.0-or-later
#include "icestab/common/csv.hpp"

#include <charconv>
#include <cstdlib>
#include <stdexcept>
#include <utility>

#include "icestab/common/io.hpp"

namespace icestab {
namespace {

bool NeedsQuotes(std::string_view text) {
  return text.find_first_of(",\"\r\n") != std::string_view::npos;
}

std::string Where(const CsvTable& t, std::size_t record) {
  return t.source() + ": record " + std::to_string(record + 1) + " (line " +
         std::to_string(t.LineOf(record)) + ")";
}

[[noreturn]] void ThrowBadCell(const CsvTable& t, std::size_t record, std::size_t column,
                               const char* what) {
  throw std::runtime_error(Where(t, record) + ", column '" + t.header()[column] + "': '" +
                           t.records()[record][column] + "' is not " + what);
}

}  // namespace

void AppendCsvCell(std::string_view text, CsvQuoting quoting, std::string* out) {
  if (quoting == CsvQuoting::kWhenNeeded && !NeedsQuotes(text)) {
    out->append(text);
    return;
  }
  *out += '"';
  for (const char ch : text) {
    if (ch == '"') *out += '"';
    *out += ch;
  }
  *out += '"';
}

std::string CsvCell(std::string_view text, CsvQuoting quoting) {
  std::string out;
  AppendCsvCell(text, quoting, &out);
  return out;
}

CsvTable::CsvTable(std::string_view text, std::string source) : source_(std::move(source)) {
  std::vector<std::string> cells;
  std::string cell;
  bool quoted = false, any = false, have_header = false;
  int line = 1, record_line = 1;
  auto end_record = [&]() {
    if (!any && cell.empty() && cells.empty()) return;  // an empty line
    cells.push_back(std::move(cell));
    if (!have_header) {
      header_ = std::move(cells);
      have_header = true;
    } else {
      records_.push_back(std::move(cells));
      lines_.push_back(record_line);
    }
    cells.clear();
    cell.clear();
    any = false;
  };
  for (std::size_t i = 0; i < text.size(); ++i) {
    const char ch = text[i];
    if (quoted) {
      if (ch == '"' && i + 1 < text.size() && text[i + 1] == '"') {
        cell += '"';
        ++i;
      } else if (ch == '"') {
        quoted = false;
      } else {
        if (ch == '\n') ++line;
        cell += ch;
      }
    } else if (ch == '"') {
      quoted = any = true;
    } else if (ch == ',') {
      cells.push_back(std::move(cell));
      cell.clear();
      any = true;
    } else if (ch == '\n' || ch == '\r') {
      if (ch == '\r' && i + 1 < text.size() && text[i + 1] == '\n') ++i;
      end_record();
      record_line = ++line;
    } else {
      cell += ch;
    }
  }
  if (quoted) {
    throw std::runtime_error(source_ + ": line " + std::to_string(record_line) +
                             ": unterminated quoted cell");
  }
  end_record();
  for (std::size_t r = 0; r < records_.size(); ++r) {
    if (records_[r].size() != header_.size()) {
      throw std::runtime_error(Where(*this, r) + ": " + std::to_string(records_[r].size()) +
                               " cells, the header has " + std::to_string(header_.size()));
    }
  }
}

CsvTable CsvTable::Read(const std::filesystem::path& path) {
  return CsvTable(ReadFile(path), path.string());
}

std::size_t CsvTable::Column(std::string_view name) const {
  for (std::size_t j = 0; j < header_.size(); ++j) {
    if (header_[j] == name) return j;
  }
  std::string columns;
  for (const std::string& h : header_) columns += (columns.empty() ? "" : ", ") + h;
  throw std::runtime_error(source_ + ": no column '" + std::string(name) + "' (columns: " +
                           columns + ")");
}

std::int64_t CsvInteger(const CsvTable& t, std::size_t record, std::size_t column) {
  const std::string& s = t.records()[record][column];
  std::int64_t v = 0;
  const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (ec != std::errc() || end != s.data() + s.size() || s.empty()) {
    ThrowBadCell(t, record, column, "an integer");
  }
  return v;
}

double CsvNumber(const CsvTable& t, std::size_t record, std::size_t column) {
  const std::string& s = t.records()[record][column];
  double v = 0.0;
  auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (ec == std::errc::result_out_of_range) {  // subnormal or huge: strtod gives the value
    char* e = nullptr;
    v = std::strtod(s.c_str(), &e);
    end = e;
    ec = std::errc();
  }
  if (ec != std::errc() || end != s.data() + s.size() || s.empty()) {
    ThrowBadCell(t, record, column, "a number");
  }
  return v;
}

}  // namespace icestab
