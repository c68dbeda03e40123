// SPDX-License-Identifier: GPL-3.0-or-later
#pragma once
// The report's figures: drawn by tools/report_figures.py from the report's CSV tables, listed
// in REPORT/figures/figures.json. Private to the report library.

#include <filesystem>
#include <string>
#include <vector>

namespace icestab::report {

/// Runs ICESTAB_PYTHON (default /usr/bin/python3) tools/report_figures.py OUT RESULTS; returns
/// "" when it succeeded, else why there are no figures. Never throws.
std::string DrawFigures(const std::filesystem::path& results, const std::filesystem::path& out);

/// One entry of figures.json.
struct FigureEntry {
  std::string name, title, caption;
};
/// The figures listed in `file` ([{"name", "title", "caption"}, ...]), in display order;
/// entries without a name are skipped. Throws FileError or std::runtime_error naming the file
/// when it is unreadable or not such a list.
std::vector<FigureEntry> ReadFigureList(const std::filesystem::path& file);

}  // namespace icestab::report
