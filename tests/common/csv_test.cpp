// SPDX-License-Identifier: GPL-3.0-or-later
// CSV: the quoting rule (docs/results-format.md, "CSV"), records read back cell for cell
// (quotes, commas and line breaks inside cells), columns found by name, and the errors of a
// malformed file.
#include "icestab/common/csv.hpp"

#include <cmath>
#include <functional>
#include <limits>
#include <string>
#include <vector>

#include <gtest/gtest.h>

namespace icestab {
namespace {

std::string ErrorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return "";
}

TEST(CsvCell, QuotedExactlyWhenACommaQuoteOrLineBreakIsInside) {
  EXPECT_EQ(CsvCell("plain text"), "plain text");
  EXPECT_EQ(CsvCell(""), "");
  EXPECT_EQ(CsvCell("a,b"), "\"a,b\"");
  EXPECT_EQ(CsvCell("say \"hi\""), "\"say \"\"hi\"\"\"");
  EXPECT_EQ(CsvCell("two\nlines"), "\"two\nlines\"");
  EXPECT_EQ(CsvCell("cr\rhere"), "\"cr\rhere\"");
  EXPECT_EQ(CsvCell("ars_lqr", CsvQuoting::kAlways), "\"ars_lqr\"");
  EXPECT_EQ(CsvCell("", CsvQuoting::kAlways), "\"\"");
}

TEST(CsvTable, ReadsBackEveryCellWritten) {
  const std::vector<std::string> cells = {"plain", "a,b", "\"quoted\"", "line\nbreak", "",
                                          "cr\r\nlf", "x"};
  std::string text = "c0,c1,c2,c3,c4,c5,c6\n";
  for (std::size_t k = 0; k < cells.size(); ++k) {
    text += (k ? "," : "") + CsvCell(cells[k], k % 2 ? CsvQuoting::kAlways
                                                     : CsvQuoting::kWhenNeeded);
  }
  text += "\n\n1,2,3,4,5,6,7\n";  // an empty line between records is skipped
  const CsvTable t(text, "memory");
  ASSERT_EQ(t.records().size(), 2u);
  EXPECT_EQ(t.records()[0], cells);
  EXPECT_EQ(t.records()[1][6], "7");
  EXPECT_EQ(t.LineOf(0), 2);
  EXPECT_EQ(t.LineOf(1), 6);  // record 0 spans lines 2-4 (two breaks inside cells)
  EXPECT_EQ(t.Column("c5"), 5u);
}

TEST(CsvTable, ReadsCrLfLineEnds) {
  const CsvTable t("a,b\r\n1,2\r\n", "crlf");
  ASSERT_EQ(t.records().size(), 1u);
  EXPECT_EQ(t.records()[0][1], "2");
}

TEST(CsvTable, MissingColumnNamesTheFileAndTheColumn) {
  const CsvTable t("run_id,status\n1,ok\n", "runs.csv");
  const std::string e = ErrorOf([&] { t.Column("cost_J"); });
  EXPECT_NE(e.find("runs.csv"), std::string::npos) << e;
  EXPECT_NE(e.find("no column 'cost_J'"), std::string::npos) << e;
  EXPECT_NE(e.find("run_id, status"), std::string::npos) << e;
}

TEST(CsvTable, RecordOfTheWrongWidthIsAnErrorWithItsLine) {
  const std::string e = ErrorOf([] { CsvTable("a,b\n1,2\n3\n", "f.csv"); });
  EXPECT_NE(e.find("f.csv: record 2 (line 3)"), std::string::npos) << e;
}

TEST(CsvTable, UnterminatedQuoteIsAnError) {
  const std::string e = ErrorOf([] { CsvTable("a\n\"open\n", "f.csv"); });
  EXPECT_NE(e.find("unterminated"), std::string::npos) << e;
}

TEST(CsvNumber, ReadsExactNumbersAndTheNonFiniteWords) {
  const CsvTable t("v\n0.1\nnan\ninf\n-inf\n5e-324\n-17\n", "n.csv");
  EXPECT_EQ(CsvNumber(t, 0, 0), 0.1);
  EXPECT_TRUE(std::isnan(CsvNumber(t, 1, 0)));
  EXPECT_EQ(CsvNumber(t, 2, 0), std::numeric_limits<double>::infinity());
  EXPECT_EQ(CsvNumber(t, 3, 0), -std::numeric_limits<double>::infinity());
  EXPECT_EQ(CsvNumber(t, 4, 0), std::numeric_limits<double>::denorm_min());
  EXPECT_EQ(CsvInteger(t, 5, 0), -17);
}

TEST(CsvNumber, TextWhereANumberBelongsIsAnErrorNamingTheCell) {
  const CsvTable t("kappa,steps\n1.5x,3.5\n", "runs.csv");
  std::string e = ErrorOf([&] { CsvNumber(t, 0, 0); });
  EXPECT_NE(e.find("runs.csv: record 1 (line 2), column 'kappa': '1.5x' is not a number"),
            std::string::npos)
      << e;
  e = ErrorOf([&] { CsvInteger(t, 0, 1); });
  EXPECT_NE(e.find("'3.5' is not an integer"), std::string::npos) << e;
}

}  // namespace
}  // namespace icestab
