// SPDX-License-Identifier: GPL-3.0-or-later
// End-to-end tests of the icestab command: exit codes, the documented outputs.
#include <sys/wait.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <regex>
#include <string>

#include <gtest/gtest.h>

#include "support/temp_dir.hpp"

namespace {

namespace fs = std::filesystem;

struct Result {
  int exit_code;
  std::string out;  // stdout and stderr together
};

Result RunIcestab(const std::string& args) {
  const std::string cmd = std::string(ICESTAB_EXE) + " " + args + " 2>&1";
  FILE* pipe = popen(cmd.c_str(), "r");
  std::string out;
  char buf[4096];
  while (std::size_t n = std::fread(buf, 1, sizeof buf, pipe)) out.append(buf, n);
  const int status = pclose(pipe);
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, out};
}

double JsonValue(const std::string& json, const std::string& key) {
  const std::regex re("\"" + key + "\": (-?[0-9.eE+-]+)");
  std::smatch m;
  if (!std::regex_search(json, m, re)) {
    ADD_FAILURE() << "no key " << key << " in " << json;
    return 0.0;
  }
  return std::stod(m[1]);
}

TEST(Cli, TrimJsonHasExactlyTheDocumentedKeysAndPaperValues) {
  const Result r = RunIcestab("trim --json");
  ASSERT_EQ(r.exit_code, 0) << r.out;
  std::regex key_re("\"([a-z_]+)\":");
  std::vector<std::string> keys;
  for (auto it = std::sregex_iterator(r.out.begin(), r.out.end(), key_re);
       it != std::sregex_iterator(); ++it) {
    keys.push_back((*it)[1]);
  }
  const std::vector<std::string> expected = {"alpha_deg", "theta_deg",   "u_mps",   "w_mps",
                                             "delta_e_rad", "delta_t", "residual"};
  EXPECT_EQ(keys, expected);
  EXPECT_NEAR(JsonValue(r.out, "alpha_deg"), 2.49, 0.02);         // paper Table 5
  EXPECT_NEAR(JsonValue(r.out, "delta_e_rad"), -0.028, 0.0005);  // paper Table 5
  EXPECT_LT(JsonValue(r.out, "residual"), 1e-9);
}

TEST(Cli, TrimWithPublishedDataGivesItsOwnTrim) {
  const Result r = RunIcestab("trim --json --aircraft campaigns/aircraft/twin_otter_published.toml");
  ASSERT_EQ(r.exit_code, 0) << r.out;
  EXPECT_NEAR(JsonValue(r.out, "alpha_deg"), 3.35, 0.01);
}

TEST(Cli, TrimThatDoesNotExistFailsWithReason) {
  const Result r = RunIcestab("trim --airspeed 250");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.out.find("throttle"), std::string::npos) << r.out;
}

TEST(Cli, BadAircraftFileIsBadInputWithFileAndLine) {
  const fs::path p = icestab::testing::TempDir() / "icestab_cli_bad_aircraft.toml";
  std::ofstream(p) << "name = \"x\"\n[geometry]\nwing_area_m2 = -1\n";
  const Result r = RunIcestab("trim --aircraft " + p.string());
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.out.find(p.string() + ":3:"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("geometry.wing_area_m2"), std::string::npos) << r.out;
}

TEST(Cli, UnknownFlagIsRejected) {
  EXPECT_NE(RunIcestab("trim --altitud 1000").exit_code, 0);
}

TEST(Cli, SimulateFig09WritesEveryScenario) {
  const fs::path out = icestab::testing::TempDir() / "icestab_cli_fig09";
  fs::remove_all(out);
  const Result r = RunIcestab("simulate campaigns/paper/fig09_open_loop.toml --out " + out.string());
  ASSERT_EQ(r.exit_code, 0) << r.out;
  for (const char* s : {"clean", "wing", "tail", "wing_and_tail"}) {
    EXPECT_TRUE(fs::exists(out / s / "timeseries.csv")) << s;
    EXPECT_TRUE(fs::exists(out / s / "summary.json")) << s;
    EXPECT_NE(r.out.find(s), std::string::npos);
  }
  EXPECT_NE(r.out.find(out.string()), std::string::npos) << "says where the outputs are";
}

TEST(Cli, SimulateBadScenarioFileWritesNothing) {
  const fs::path p = icestab::testing::TempDir() / "icestab_cli_bad_scenario.toml";
  std::ofstream(p) << "aircraft = \"campaigns/aircraft/twin_otter.toml\"\n"
                      "[[scenario]]\nname = \"a\"\n[scenario.simulation]\nt_end = -1\n";
  const fs::path out = icestab::testing::TempDir() / "icestab_cli_bad_out";
  fs::remove_all(out);
  const Result r = RunIcestab("simulate " + p.string() + " --out " + out.string());
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.out.find(":5:"), std::string::npos) << r.out;
  EXPECT_FALSE(fs::exists(out));
}

}  // namespace
