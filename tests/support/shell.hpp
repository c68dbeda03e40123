// SPDX-License-Identifier: GPL-3.0-or-later
#pragma once
// Running a shell command from a test and reading a whole file: what the command-line and
// store tests share.
#include <sys/wait.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>

namespace icestab::testing {

/// A finished command: its exit code (−1 if it did not exit normally) and what it printed.
struct ShellResult {
  int exit_code;
  std::string out;  ///< stdout and stderr together
};

/// Runs `command` with /bin/sh, stderr into stdout.
inline ShellResult RunShell(const std::string& command) {
  const std::string cmd = command + " 2>&1";
  FILE* pipe = popen(cmd.c_str(), "r");
  if (pipe == nullptr) return {-1, "popen failed for: " + command};
  std::string out;
  char buf[4096];
  while (std::size_t n = std::fread(buf, 1, sizeof buf, pipe)) out.append(buf, n);
  const int status = pclose(pipe);
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, out};
}

/// The bytes of the file at `path` ("" if it cannot be read).
inline std::string Slurp(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

}  // namespace icestab::testing
