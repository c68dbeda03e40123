// SPDX-License-Identifier: GPL-3.0-or-later
#pragma once
/// @file Exact, locale-independent number formatting, JSON string escaping and atomic file
/// writes, shared by every writer of icestab outputs.

#include <filesystem>
#include <string>
#include <string_view>

namespace icestab {

/// Shortest decimal text that reads back to exactly `v` (std::to_chars); "nan"/"inf" as such.
std::string FormatExact(double v);
/// Appends FormatExact(v) to *out without a temporary string.
void AppendExact(double v, std::string* out);
/// `s` as a JSON string literal, quotes included.
std::string JsonQuote(std::string_view s);
/// A JSON number for v; non-finite values become null (JSON has no NaN).
std::string JsonNumber(double v);

/// Writes `content` to `path` through a temporary file in the same folder, flushed and renamed
/// over the target, so a reader never sees a half-written file. Creates missing folders.
/// Throws std::runtime_error with the path and the system's reason when it cannot.
void WriteFileAtomic(const std::filesystem::path& path, std::string_view content);

}  // namespace icestab
