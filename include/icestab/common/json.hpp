// SPDX-License-Identifier: GPL-3.0-or-later
#pragma once
/// @file JSON files through nlohmann/json (Debian nlohmann-json3-dev): the one reader and the
/// one writer of icestab's JSON files (manifest.json, figures.json). summary.json and the
/// frozen dump keep their hand-written layout (JsonQuote/JsonNumber in text.hpp), so that their
/// bytes do not change. Thread-safe.

#include <filesystem>

#include <nlohmann/json.hpp>

namespace icestab {

/// Parses the JSON file at `path`. Throws FileError (io.hpp) when it cannot be read, and
/// std::runtime_error "PATH: not valid JSON: REASON" when it does not parse.
nlohmann::json ReadJsonFile(const std::filesystem::path& path);

/// Writes `j` to `path` atomically (WriteFileAtomic), indented by two spaces, with a final
/// newline; non-finite numbers become null, invalid UTF-8 in strings becomes U+FFFD. Throws
/// FileError.
void WriteJsonFile(const std::filesystem::path& path, const nlohmann::ordered_json& j);

}  // namespace icestab
