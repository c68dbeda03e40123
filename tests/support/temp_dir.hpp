// SPDX-License-Identifier: GPL-3.0-or-later
#pragma once
// A temporary folder of the test process's own (mkdtemp), removed when the process ends, so
// that test programs running at the same time (ctest -j, two checkouts) never share files.
#include <filesystem>
#include <system_error>

#include "icestab/common/io.hpp"

namespace icestab::testing {

inline const std::filesystem::path& TempDir() {
  struct Folder {
    std::filesystem::path path = MakeUniqueTempFolder("icestab_test");
    ~Folder() {
      std::error_code ec;
      std::filesystem::remove_all(path, ec);
    }
  };
  static const Folder folder;
  return folder.path;
}

/// TempDir()/name, created if missing.
inline std::filesystem::path TempDir(const char* name) {
  const std::filesystem::path dir = TempDir() / name;
  std::filesystem::create_directories(dir);
  return dir;
}

}  // namespace icestab::testing
