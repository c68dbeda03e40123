// SPDX-License-Identifier: GPL-3.0-or-later
#include "icestab/campaign/scenario.hpp"

#include <algorithm>
#include <filesystem>
#include <memory>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "support/temp_dir.hpp"

#include "icestab/campaign/scenario_outputs.hpp"
#include "icestab/common/input_error.hpp"
#include "support/test_aircraft.hpp"

namespace icestab {
namespace {

namespace fs = std::filesystem;
const fs::path kSource(ICESTAB_SOURCE_DIR);

fs::path Write(const std::string& name, const std::string& text) {
  const fs::path dir = icestab::testing::TempDir("icestab_scenario_test");
  fs::create_directories(dir);
  const fs::path p = dir / (name + ".toml");
  std::ofstream(p) << text;
  return p;
}

const std::string kAircraftLine =
    "aircraft = \"" + (kSource / "campaigns/aircraft/twin_otter.toml").string() + "\"\n";

std::vector<InputProblem> Problems(const fs::path& p) {
  try {
    LoadScenarioFile(p);
  } catch (const InputError& e) {
    return e.problems();
  }
  ADD_FAILURE() << "no InputError for " << p;
  return {};
}

TEST(ScenarioFile, Fig09LoadsFourScenariosWithOverrides) {
  const ScenarioFile f = LoadScenarioFile(kSource / "campaigns/paper/fig09_open_loop.toml");
  ASSERT_EQ(f.scenarios.size(), 4u);
  const char* names[] = {"clean", "wing", "tail", "wing_and_tail"};
  const IcingConfiguration configs[] = {IcingConfiguration::kNone, IcingConfiguration::kWing,
                                        IcingConfiguration::kTail,
                                        IcingConfiguration::kWingAndTail};
  for (int i = 0; i < 4; ++i) {
    EXPECT_EQ(f.scenarios[i].name, names[i]);
    EXPECT_EQ(f.scenarios[i].icing.configuration, configs[i]);
    EXPECT_EQ(f.scenarios[i].icing.kappa, 3.0);   // from the file-level [icing]
    EXPECT_EQ(f.scenarios[i].icing.start_s, 1.0);
    EXPECT_EQ(f.scenarios[i].icing.duration_s, 99.0);
    EXPECT_EQ(f.scenarios[i].loop.simulation.dt_s, 0.1);
    EXPECT_EQ(f.scenarios[i].loop.simulation.t_end_s, 100.0);
    EXPECT_EQ(f.scenarios[i].trim.altitude_m, 1713.0);
  }
  // One aircraft object shared by all scenarios.
  EXPECT_EQ(f.scenarios[0].aircraft.get(), f.scenarios[3].aircraft.get());
}

TEST(ScenarioFile, RelativeAircraftPathResolvesFromAncestorFolders) {
  // fig09 names "campaigns/aircraft/twin_otter.toml", relative to the repository root: it must
  // resolve from any working directory.
  const fs::path cwd = fs::current_path();
  fs::current_path(icestab::testing::TempDir());
  EXPECT_NO_THROW(LoadScenarioFile(kSource / "campaigns/paper/fig09_open_loop.toml"));
  fs::current_path(cwd);
}

TEST(ScenarioFile, UnknownKeyInScenarioTableSuggestsTheRightOne) {
  const fs::path p = Write("typo", kAircraftLine +
                                       "[[scenario]]\nname = \"a\"\n"
                                       "[scenario.icing]\nkapa = 2.0\n");
  const auto problems = Problems(p);
  ASSERT_EQ(problems.size(), 1u);
  EXPECT_EQ(problems[0].key, "scenario[0].icing.kapa");
  EXPECT_EQ(problems[0].line, 5);
  EXPECT_NE(problems[0].allowed.find("did you mean \"kappa\""), std::string::npos);
}

TEST(ScenarioFile, KappaOutsideRangeWithoutExtrapolationIsRejected) {
  const fs::path p = Write("kappa", kAircraftLine + "[icing]\nkappa = 3.5\n"
                                                    "[[scenario]]\nname = \"a\"\n");
  const auto problems = Problems(p);
  ASSERT_EQ(problems.size(), 1u);
  EXPECT_EQ(problems[0].key, "icing.kappa");
  EXPECT_EQ(problems[0].given, "3.5");
  EXPECT_EQ(problems[0].line, 3);
  EXPECT_NE(problems[0].allowed.find("allow_extrapolation = true"), std::string::npos);
}

TEST(ScenarioFile, KappaOutsideRangeWithExtrapolationIsAccepted) {
  const fs::path p = Write("kappa_ok", kAircraftLine +
                                           "[icing]\nkappa = 6.0\nallow_extrapolation = true\n"
                                           "[[scenario]]\nname = \"a\"\n");
  const ScenarioFile f = LoadScenarioFile(p);
  EXPECT_EQ(f.scenarios[0].icing.kappa, 6.0);
}

TEST(ScenarioFile, BadEnumValueListsTheChoices) {
  const fs::path p = Write("enum", kAircraftLine + "[[scenario]]\nname = \"a\"\n"
                                                   "icing.configuration = \"both\"\n");
  const auto problems = Problems(p);
  ASSERT_EQ(problems.size(), 1u);
  EXPECT_EQ(problems[0].key, "scenario[0].icing.configuration");
  EXPECT_NE(problems[0].allowed.find("\"wing_and_tail\""), std::string::npos);
}

TEST(ScenarioFile, MissingAircraftFileIsReportedWithItsKey) {
  const fs::path p = Write("noac", "aircraft = \"nowhere/plane.toml\"\n"
                                   "[[scenario]]\nname = \"a\"\n");
  const auto problems = Problems(p);
  ASSERT_EQ(problems.size(), 1u);
  EXPECT_EQ(problems[0].key, "aircraft");
  EXPECT_EQ(problems[0].problem, "aircraft file not found");
  EXPECT_EQ(problems[0].line, 1);
}

TEST(ScenarioFile, ProblemsInTheAircraftFileAreReportedWithThatFile) {
  std::ifstream in(kSource / "campaigns/aircraft/twin_otter.toml");
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  text.replace(text.find("iyy_kgm2 = 30969.0"), 18, "iyy_kgm2 = -1.0");
  const fs::path ac = Write("bad_aircraft", text);
  const fs::path p = Write("uses_bad", "aircraft = \"" + ac.string() + "\"\n"
                                       "[[scenario]]\nname = \"a\"\n");
  const auto problems = Problems(p);
  ASSERT_EQ(problems.size(), 1u);
  EXPECT_EQ(problems[0].file, ac.string());
  EXPECT_EQ(problems[0].key, "mass.iyy_kgm2");
}

TEST(ScenarioFile, DuplicateAndInvalidNamesAreRejected) {
  const fs::path p = Write("names", kAircraftLine +
                                        "[[scenario]]\nname = \"a\"\n"
                                        "[[scenario]]\nname = \"a\"\n"
                                        "[[scenario]]\nname = \"../x\"\n");
  const auto problems = Problems(p);
  ASSERT_EQ(problems.size(), 2u);
  EXPECT_EQ(problems[0].problem, "duplicate scenario name");
  EXPECT_EQ(problems[1].problem, "not usable as a folder name");
}

// Issue 18: without [[scenario]] tables the top-level name names the output folder
// (DIR/<name>) and the campaign's default store (results/<name>): one folder name only.
TEST(ScenarioFile, TopLevelNameThatIsNotOneFolderNameIsRejected) {
  const std::vector<std::pair<std::string, std::string>> names = {
      {"up", "../../../x"},   {"absolute", "/tmp/icestab_escape"}, {"nested", "a/b"},
      {"dotdot", ".."},       {"dot", "."},                        {"empty", ""},
      {"backslash", "a\\\\b"}, {"nul", "a\\u0000b"},         {"newline", "a\\nb"}};
  for (const auto& [label, name] : names) {
    const fs::path p = Write("badname_" + label, "name = \"" + name + "\"\n" + kAircraftLine);
    const auto problems = Problems(p);
    ASSERT_EQ(problems.size(), 1u) << label;
    EXPECT_EQ(problems[0].key, "name") << label;
    EXPECT_EQ(problems[0].line, 1) << label;
    EXPECT_EQ(problems[0].file, p.string()) << label;
    EXPECT_NE(problems[0].problem.find("not usable as a folder name"), std::string::npos)
        << label << ": " << problems[0].problem;
    EXPECT_NE(problems[0].allowed.find("one folder name"), std::string::npos) << label;
  }
  // One component with other characters is a name (only separators, '.', '..', control
  // characters and the empty name are refused).
  const ScenarioFile f = LoadScenarioFile(Write("goodname", "name = \"Fig 13, kappa=3 (a)\"\n" + kAircraftLine));
  EXPECT_EQ(f.scenarios[0].name, "Fig 13, kappa=3 (a)");
}

TEST(ScenarioFile, WithoutScenarioTablesTheFileIsOneScenarioNamedAfterIt) {
  const ScenarioFile f = LoadScenarioFile(Write("lonely", kAircraftLine));
  ASSERT_EQ(f.scenarios.size(), 1u);
  EXPECT_EQ(f.scenarios[0].name, "lonely");
}

TEST(ScenarioFile, ListsOfKappaAreForCampaignsNotScenarioFiles) {
  const fs::path p = Write("kappalist", kAircraftLine + "[icing]\nkappa = [1.0, 2.0]\n"
                                                        "[[scenario]]\nname = \"a\"\n");
  const auto problems = Problems(p);
  ASSERT_EQ(problems.size(), 1u);
  EXPECT_NE(problems[0].problem.find("expands to 2 runs"), std::string::npos);
  EXPECT_NE(problems[0].allowed.find("icestab run"), std::string::npos);
}

TEST(ScenarioFile, NonPositiveStepIsRejected) {
  const fs::path p = Write("dt", kAircraftLine + "[simulation]\ndt = 0\n"
                                                 "[[scenario]]\nname = \"a\"\n");
  const auto problems = Problems(p);
  ASSERT_EQ(problems.size(), 1u);
  EXPECT_EQ(problems[0].key, "simulation.dt");
  EXPECT_NE(problems[0].allowed.find("(s)"), std::string::npos);
}

TEST(ScenarioFile, RunWritesTimeSeriesWithTheDocumentedHeader) {
  const fs::path p = Write("short", kAircraftLine + "[simulation]\nt_end = 2.0\n"
                                                    "[[scenario]]\nname = \"s\"\n");
  const ScenarioFile f = LoadScenarioFile(p);
  const FlightResult o = Fly(f.scenarios[0]);
  ASSERT_EQ(ToString(o.status), "ok") << o.message;
  const fs::path out = icestab::testing::TempDir("icestab_scenario_test") / "out";
  WriteScenarioOutputs(out, f.scenarios[0], o);
  std::ifstream csv(out / "s" / "timeseries.csv");
  std::string header;
  std::getline(csv, header);
  EXPECT_EQ(header, "t,h,w,q,theta,u,alpha,V,delta_e,delta_t,x,ice");
  int rows = 0;
  for (std::string line; std::getline(csv, line);) ++rows;
  EXPECT_EQ(rows, 21);
  EXPECT_TRUE(fs::exists(out / "s" / "summary.json"));
  EXPECT_FALSE(fs::exists(out / "s" / "summary.json.tmp"));
}

TEST(ScenarioFile, FrozenCsvCarriesEachDesignsRefinementSteps) {
  // frozen.csv's riccati_steps / riccati_chord_steps are the design records' counts, column
  // for column under the documented names; warm designs take at least Kleinman's step, chord
  // steps are some of the steps, and along this climb the chord steps are used.
  const ScenarioFile f = LoadScenarioFile(kSource / "campaigns/paper/fig11_climb.toml");
  const auto full = std::find_if(f.scenarios.begin(), f.scenarios.end(),
                                 [](const FlightSpec& s) { return s.name == "full"; });
  ASSERT_NE(full, f.scenarios.end());
  FlightSpec s = *full;
  s.loop.simulation.t_end_s = 15.0;
  const FlightResult o = Fly(s);
  ASSERT_EQ(ToString(o.status), "ok") << o.message;
  const std::string csv = FrozenCsv(s, o.loop.frozen);
  const auto split = [](const std::string& row) {
    std::vector<std::string> cells;
    std::istringstream fields(row);
    for (std::string cell; std::getline(fields, cell, ',');) cells.push_back(cell);
    return cells;
  };
  std::istringstream in(csv);
  std::string line;
  std::getline(in, line);
  const std::vector<std::string> header = split(line);
  const auto column = [&](const std::string& name) {
    return static_cast<int>(std::find(header.begin(), header.end(), name) - header.begin());
  };
  const int steps_col = column("riccati_steps"), chord_col = column("riccati_chord_steps");
  const int path_col = column("riccati_path");
  ASSERT_LT(steps_col, static_cast<int>(header.size()));
  ASSERT_LT(chord_col, static_cast<int>(header.size()));
  std::size_t row = 0;
  long chords = 0;
  for (; std::getline(in, line); ++row) {
    const std::vector<std::string> cells = split(line);
    ASSERT_LT(row, o.loop.frozen.size());
    const LoopDesign& d = o.loop.frozen[row].design;
    EXPECT_EQ(std::stoi(cells[steps_col]), d.newton_iterations) << "row " << row;
    EXPECT_EQ(std::stoi(cells[chord_col]), d.chord_iterations) << "row " << row;
    EXPECT_LE(d.chord_iterations, d.newton_iterations) << "row " << row;
    if (cells[path_col] == "warm") {
      EXPECT_GE(d.newton_iterations, 1) << "row " << row;
    }
    chords += d.chord_iterations;
  }
  EXPECT_EQ(row, o.loop.frozen.size());
  EXPECT_GT(row, 40u);
  EXPECT_GT(chords, 0);
}

// The same FlightSpec, whether a scenario file or C++ (docs/api.md's example) describes it.
TEST(ScenarioFile, FileFlightEqualsTheSameFlightBuiltInCpp) {
  const ScenarioFile f = LoadScenarioFile(fs::path(ICESTAB_SOURCE_DIR) / "campaigns" / "paper" /
                                          "fig11_climb.toml");
  const auto full = std::find_if(f.scenarios.begin(), f.scenarios.end(),
                                 [](const FlightSpec& s) { return s.name == "full"; });
  ASSERT_NE(full, f.scenarios.end());
  FlightSpec cpp;
  cpp.aircraft = std::make_shared<const Aircraft>(LoadAircraft(testing::AircraftFile()));
  cpp.icing.kappa = 3.0;
  cpp.loop.h_ref_m = 1800.0;
  cpp.loop.steps = 3;
  cpp.controller = ArsLqrSpec{};
  const FlightResult from_file = Fly(*full);
  const FlightResult from_cpp = Fly(cpp);
  ASSERT_EQ(from_file.status, FlightStatus::kOk) << from_file.message;
  EXPECT_EQ(from_cpp.loop.summary.cost_J, from_file.loop.summary.cost_J);
  EXPECT_EQ(from_cpp.loop.summary.final_h_err_m, from_file.loop.summary.final_h_err_m);
  EXPECT_EQ(from_cpp.loop.summary.n_redesigns, 334);
  ASSERT_EQ(from_cpp.loop.frozen.size(), from_file.loop.frozen.size());
  EXPECT_EQ(from_cpp.loop.frozen.back().design.K, from_file.loop.frozen.back().design.K);
}

TEST(ScenarioFile, CsvNumbersRoundTripExactly) {
  std::vector<ClosedLoopSample> samples(1);
  samples[0].base = {0.1, 1713.0000000000002, 1.0 / 3.0, -1e-300, 0.1, 57.3,
                     0.0, 1.0,                -0.0,     0.5,    2.0, 1.0};
  const std::string csv = TimeSeriesCsv(samples);
  const std::string row = csv.substr(csv.find('\n') + 1);
  EXPECT_EQ(row.substr(0, row.find(',', 4)), "0.1,1713.0000000000002");
  EXPECT_NE(row.find("0.3333333333333333,"), std::string::npos);
  EXPECT_NE(row.find("-1e-300,"), std::string::npos);
}

}  // namespace
}  // namespace icestab
