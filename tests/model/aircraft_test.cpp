// SPDX-License-Identifier: GPL-3.0-or-later
#include "icestab/model/aircraft.hpp"

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include <gtest/gtest.h>

#include "support/temp_dir.hpp"

#include "icestab/common/input_error.hpp"
#include "support/test_aircraft.hpp"

namespace icestab {
namespace {

namespace fs = std::filesystem;
using testing::AircraftFile;

std::string ReadFile(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// A copy of the shipped aircraft file with `from` replaced by `to` (which must occur).
fs::path Mutated(const std::string& test_name, const std::string& from, const std::string& to) {
  std::string text = ReadFile(AircraftFile());
  const std::size_t pos = text.find(from);
  EXPECT_NE(pos, std::string::npos) << from;
  if (pos != std::string::npos) text.replace(pos, from.size(), to);
  const fs::path dir = icestab::testing::TempDir("icestab_aircraft_test");
  fs::create_directories(dir);
  const fs::path p = dir / (test_name + ".toml");
  std::ofstream(p) << text;
  return p;
}

// Line number (1-based) of the first line containing `needle` in `p`.
int LineOf(const fs::path& p, const std::string& needle) {
  std::ifstream in(p);
  std::string line;
  for (int n = 1; std::getline(in, line); ++n) {
    if (line.find(needle) != std::string::npos) return n;
  }
  return -1;
}

InputError LoadExpectingError(const fs::path& p) {
  try {
    LoadAircraft(p);
  } catch (const InputError& e) {
    return e;
  }
  ADD_FAILURE() << "no InputError for " << p;
  return InputError({});
}

TEST(AircraftFile, ShippedFilesLoadWithTheirSources) {
  const Aircraft ac = LoadAircraft(AircraftFile());
  EXPECT_DOUBLE_EQ(ac.wing_area_m2, 39.019);
  EXPECT_DOUBLE_EQ(ac.mass_kg, 45100.0 / 9.80665);
  EXPECT_DOUBLE_EQ(ac.aero[Aero::kCZ0], -0.45);
  EXPECT_DOUBLE_EQ(ac.aero[Aero::kCm0], 0.0082);
  EXPECT_DOUBLE_EQ(ac.max_thrust_N(), 2 * 24230.0);
  EXPECT_NEAR(ac.limits.elevator_max_rad, 25.0 * 3.14159265358979 / 180.0, 1e-12);
  const Aircraft pub = LoadAircraft(AircraftFile("twin_otter_published.toml"));
  EXPECT_DOUBLE_EQ(pub.aero[Aero::kCZ0], -0.36);
  EXPECT_DOUBLE_EQ(pub.aero[Aero::kCm0], 0.04);
}

TEST(AircraftFile, UnknownKeyIsNamedWithLineAndSuggestion) {
  const fs::path p = Mutated("unknown", "iyy_kgm2 = 30969.0", "iyy_kgm2 = 30969.0\niyy_kg = 1.0");
  const InputError e = LoadExpectingError(p);
  ASSERT_EQ(e.problems().size(), 1u) << e.what();
  const InputProblem& q = e.problems()[0];
  EXPECT_EQ(q.key, "mass.iyy_kg");
  EXPECT_EQ(q.problem, "unknown key");
  EXPECT_EQ(q.line, LineOf(p, "iyy_kg = 1.0"));
  EXPECT_NE(q.allowed.find("did you mean \"iyy_kgm2\""), std::string::npos) << q.allowed;
  EXPECT_NE(std::string(e.what()).find(p.string() + ":" + std::to_string(q.line)),
            std::string::npos)
      << e.what();
}

TEST(AircraftFile, MissingKeyIsNamedWithWhatIsAllowed) {
  const fs::path p = Mutated("missing", "wing_span_m = 19.812", "");
  const InputError e = LoadExpectingError(p);
  ASSERT_EQ(e.problems().size(), 1u) << e.what();
  EXPECT_EQ(e.problems()[0].key, "geometry.wing_span_m");
  EXPECT_EQ(e.problems()[0].problem, "missing required key");
  EXPECT_EQ(e.problems()[0].line, LineOf(p, "[geometry]"));
  EXPECT_NE(e.problems()[0].allowed.find("> 0 (m)"), std::string::npos);
}

TEST(AircraftFile, WrongTypeIsRejected) {
  const fs::path p = Mutated("type", "engines = 2 ", "engines = \"two\" ");
  const InputError e = LoadExpectingError(p);
  ASSERT_EQ(e.problems().size(), 1u) << e.what();
  EXPECT_EQ(e.problems()[0].key, "propulsion.engines");
  EXPECT_EQ(e.problems()[0].problem, "wrong type: a string");
  EXPECT_EQ(e.problems()[0].given, "\"two\"");
  EXPECT_NE(e.problems()[0].allowed.find("an integer in [1, 16]"), std::string::npos);
}

TEST(AircraftFile, NegativeMassIsNonPhysical) {
  const fs::path p = Mutated("mass", "weight_N = 45100.0", "weight_N = -45100.0");
  const InputError e = LoadExpectingError(p);
  ASSERT_EQ(e.problems().size(), 1u) << e.what();
  EXPECT_EQ(e.problems()[0].key, "mass.weight_N");
  EXPECT_EQ(e.problems()[0].problem, "value out of range");
  EXPECT_EQ(e.problems()[0].given, "-45100.0");
  EXPECT_EQ(e.problems()[0].allowed, "a finite number > 0 (N)");
  EXPECT_EQ(e.problems()[0].line, LineOf(p, "weight_N = -45100.0"));
}

TEST(AircraftFile, ZeroWingAreaIsNonPhysical) {
  const fs::path p = Mutated("area", "wing_area_m2 = 39.019", "wing_area_m2 = 0");
  const InputError e = LoadExpectingError(p);
  ASSERT_EQ(e.problems().size(), 1u) << e.what();
  EXPECT_EQ(e.problems()[0].key, "geometry.wing_area_m2");
  EXPECT_EQ(e.problems()[0].given, "0");
}

TEST(AircraftFile, WrongSignOfStabilityDerivativeIsRejected) {
  const fs::path p = Mutated("sign", "Cm_alpha = -1.31", "Cm_alpha = 1.31");
  const InputError e = LoadExpectingError(p);
  ASSERT_EQ(e.problems().size(), 1u) << e.what();
  EXPECT_EQ(e.problems()[0].key, "aero.Cm_alpha");
  EXPECT_EQ(e.problems()[0].allowed, "a finite number < 0 (1/rad)");
}

TEST(AircraftFile, ReversedLimitsAreRejected) {
  const fs::path p = Mutated("limits", "throttle_max = 1.0", "throttle_max = 0.0");
  const InputError e = LoadExpectingError(p);
  ASSERT_EQ(e.problems().size(), 1u) << e.what();
  EXPECT_EQ(e.problems()[0].key, "limits.throttle_max");
  EXPECT_EQ(e.problems()[0].problem, "must exceed throttle_min");
}

TEST(AircraftFile, AllProblemsOfAFileAreReportedAtOnce) {
  std::string text = ReadFile(AircraftFile());
  auto replace = [&text](const std::string& a, const std::string& b) {
    text.replace(text.find(a), a.size(), b);
  };
  replace("weight_N = 45100.0", "weight_N = -1.0");
  replace("wing_span_m = 19.812", "wing_spam_m = 19.812");
  replace("CX0 = -0.0488 ", "CX0 = \"x\" ");
  const fs::path p = icestab::testing::TempDir("icestab_aircraft_test") / "many.toml";
  std::ofstream(p) << text;
  const InputError e = LoadExpectingError(p);
  // weight out of range, wing_span_m missing, wing_spam_m unknown, CX0 wrong type.
  ASSERT_EQ(e.problems().size(), 4u) << e.what();
  const std::string all = e.what();
  for (const char* key : {"mass.weight_N", "geometry.wing_span_m", "geometry.wing_spam_m",
                          "aero.CX0"}) {
    EXPECT_NE(all.find(std::string("key '") + key + "'"), std::string::npos) << key;
  }
  // Sorted by position in the file.
  for (std::size_t i = 1; i < e.problems().size(); ++i) {
    EXPECT_LE(e.problems()[i - 1].line, e.problems()[i].line);
  }
}

TEST(AircraftFile, SyntaxErrorGivesLineAndColumn) {
  const fs::path p = Mutated("syntax", "mean_chord_m = 1.9812", "mean_chord_m = = 1.9812");
  const InputError e = LoadExpectingError(p);
  ASSERT_EQ(e.problems().size(), 1u);
  EXPECT_EQ(e.problems()[0].line, LineOf(p, "mean_chord_m = = 1.9812"));
  EXPECT_GT(e.problems()[0].column, 0);
  EXPECT_NE(e.problems()[0].problem.find("TOML syntax error"), std::string::npos);
}

TEST(AircraftFile, MissingFileIsReported) {
  const InputError e = LoadExpectingError("/nonexistent/aircraft.toml");
  ASSERT_EQ(e.problems().size(), 1u);
  EXPECT_EQ(e.problems()[0].problem, "file not found");
  EXPECT_EQ(e.problems()[0].file, "/nonexistent/aircraft.toml");
}

TEST(AircraftFile, MissingTableIsReported) {
  std::string text = ReadFile(AircraftFile());
  const std::size_t a = text.find("[propulsion]");
  const std::size_t b = text.find("[limits]");
  text.erase(a, b - a);
  const fs::path p = icestab::testing::TempDir("icestab_aircraft_test") / "notable.toml";
  std::ofstream(p) << text;
  const InputError e = LoadExpectingError(p);
  ASSERT_EQ(e.problems().size(), 1u) << e.what();
  EXPECT_EQ(e.problems()[0].key, "propulsion");
  EXPECT_EQ(e.problems()[0].problem, "missing required key");
}

}  // namespace
}  // namespace icestab
