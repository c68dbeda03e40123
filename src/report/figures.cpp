// SPDX-License-Identifier: GPL-3.0-or-later
#include "figures.hpp"

#include <cstdlib>
#include <stdexcept>

#include <sys/wait.h>
#include <unistd.h>

#include "icestab/common/json.hpp"

namespace icestab::report {

std::string DrawFigures(const std::filesystem::path& results, const std::filesystem::path& out) {
  namespace fs = std::filesystem;
  const char* env_python = std::getenv("ICESTAB_PYTHON");
  const std::string python = env_python != nullptr ? env_python : "/usr/bin/python3";
  fs::path script = fs::path(ICESTAB_SOURCE_DIR) / "tools" / "report_figures.py";
  if (!fs::exists(script)) script = fs::path("tools") / "report_figures.py";
  if (!fs::exists(script)) return "tools/report_figures.py not found";
  // The script's environment: ours, with OPENBLAS_NUM_THREADS=1 unless it is set (numpy's
  // OpenBLAS otherwise starts a thread per core that spins while the single-threaded script
  // draws; docs/report.md). Built before fork: the child only calls execve.
  std::vector<std::string> env_text;
  bool has_blas_threads = false;
  for (char** e = environ; *e != nullptr; ++e) {
    env_text.emplace_back(*e);
    has_blas_threads |= env_text.back().rfind("OPENBLAS_NUM_THREADS=", 0) == 0;
  }
  if (!has_blas_threads) env_text.emplace_back("OPENBLAS_NUM_THREADS=1");
  std::vector<char*> envp;
  for (std::string& e : env_text) envp.push_back(e.data());
  envp.push_back(nullptr);
  std::string python_arg = python, script_arg = script.string(), out_arg = out.string(),
              results_arg = results.string();
  char* const argv[] = {python_arg.data(), script_arg.data(), out_arg.data(), results_arg.data(),
                        nullptr};
  const pid_t pid = fork();
  if (pid < 0) return "cannot start the figure script";
  if (pid == 0) {
    execve(python.c_str(), argv, envp.data());
    _exit(127);
  }
  int status = 0;
  waitpid(pid, &status, 0);
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
    return "the figure script failed (" + python + " " + script.string() + ", exit " +
           std::to_string(WIFEXITED(status) ? WEXITSTATUS(status) : -1) +
           "); is python3-matplotlib installed?";
  }
  return "";
}

std::vector<FigureEntry> ReadFigureList(const std::filesystem::path& file) {
  const nlohmann::json j = ReadJsonFile(file);
  if (!j.is_array()) throw std::runtime_error(file.string() + ": not a list of figures");
  std::vector<FigureEntry> out;
  try {
    for (const nlohmann::json& e : j) {
      FigureEntry f{e.value("name", ""), e.value("title", ""), e.value("caption", "")};
      if (!f.name.empty()) out.push_back(std::move(f));
    }
  } catch (const nlohmann::json::exception& e) {
    throw std::runtime_error(file.string() + ": not a list of figures: " + e.what());
  }
  return out;
}

}  // namespace icestab::report
