// SPDX-License-Identifier: GPL-3.0-or-later
#include "icestab/common/input_error.hpp"

#include <sstream>

namespace icestab {
namespace {

std::string JoinProblems(const std::vector<InputProblem>& problems) {
  std::ostringstream out;
  for (std::size_t i = 0; i < problems.size(); ++i) {
    if (i > 0) out << '\n';
    out << problems[i].ToString();
  }
  return out.str();
}

}  // namespace

std::string InputProblem::ToString() const {
  std::ostringstream out;
  out << file;
  if (line > 0) {
    out << ':' << line;
    if (column > 0) out << ':' << column;
  }
  out << ": ";
  if (!key.empty()) out << "key '" << key << "': ";
  out << problem;
  if (!given.empty()) out << "; given: " << given;
  if (!allowed.empty()) out << "; allowed: " << allowed;
  return out.str();
}

InputError::InputError(std::vector<InputProblem> problems)
    : std::runtime_error(JoinProblems(problems)), problems_(std::move(problems)) {}

}  // namespace icestab
