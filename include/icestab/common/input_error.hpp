// SPDX-License-Identifier: GPL-3.0-or-later
#pragma once
/// @file Bad-input errors (style kind 2): thrown before any work starts, carrying every
/// problem found in a file so the user can fix them all at once.

#include <stdexcept>
#include <string>
#include <vector>

namespace icestab {

/// One problem in an input file: where it is, which key, what was given, what is allowed.
struct InputProblem {
  std::string file = {};     ///< path as the user gave it
  int line = 0;         ///< 1-based; 0 when the problem has no position (missing file)
  int column = 0;       ///< 1-based; 0 when unknown
  std::string key = {};      ///< dotted key path, e.g. "mass.weight_N"; empty for file-level problems
  std::string problem = {};  ///< what is wrong, e.g. "value out of range"
  std::string given = {};    ///< the value given, as written; empty when the key is missing
  std::string allowed = {};  ///< what is allowed, e.g. "a number > 0 (N)"

  /// "file:line:col: key 'k': problem; given: v; allowed: a".
  std::string ToString() const;
};

/// Thrown for bad input (files, flags). what() lists every problem, one per line.
class InputError : public std::runtime_error {
 public:
  explicit InputError(std::vector<InputProblem> problems);
  const std::vector<InputProblem>& problems() const { return problems_; }

 private:
  std::vector<InputProblem> problems_;
};

}  // namespace icestab
