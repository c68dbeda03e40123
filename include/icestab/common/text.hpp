// SPDX-License-Identifier: GPL-3.0-or-later
#pragma once
/// @file Exact, locale-independent number formatting and JSON string escaping, shared by every
/// writer of icestab outputs (summary.json and the frozen dump are written with these, byte for
/// byte; JSON files that may change layout use json.hpp). Pure functions, thread-safe.

#include <string>
#include <string_view>

// WriteFileAtomic, for the writers that format with these functions and write the result.
#include <optional>
#include <string_view>

#include "icestab/common/io.hpp"

namespace icestab {

/// Shortest decimal text that reads back to exactly `v` (std::to_chars); "nan"/"inf" as such.
std::string FormatExact(double v);
/// Appends FormatExact(v) to *out without a temporary string.
void AppendExact(double v, std::string* out);
/// `s` as a JSON string literal, quotes included.
std::string JsonQuote(std::string_view s);
/// A JSON number for v; non-finite values become null (JSON has no NaN).
std::string JsonNumber(double v);

/// The value of `all` whose ToString is `s` (the inverse of an enum's ToString), or nullopt.
template <typename Enum, std::size_t N>
std::optional<Enum> ParseByName(std::string_view s, const Enum (&all)[N]) {
  for (Enum e : all) {
    if (ToString(e) == s) return e;
  }
  return std::nullopt;
}

}  // namespace icestab
