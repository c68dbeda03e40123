// SPDX-License-Identifier: GPL-3.0-or-later
// End-to-end tests of the icestab command: exit codes, the documented outputs.
#include <sys/wait.h>

#include <array>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iterator>
#include <regex>
#include <string>
#include <utility>
#include <vector>

#include <gtest/gtest.h>

#include "support/shell.hpp"
#include "support/temp_dir.hpp"

namespace {

namespace fs = std::filesystem;
using Result = icestab::testing::ShellResult;
using icestab::testing::RunShell;

Result RunIcestab(const std::string& args) { return RunShell(std::string(ICESTAB_EXE) + " " + args); }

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

// Issue 18: every command-line mistake is bad input, exit 1 with CLI11's message (CLI11's own
// codes were 105 to 109); --help and --version exit 0.
TEST(Cli, EveryUsageMistakeExitsOneWithItsMessage) {
  const std::vector<std::pair<std::string, std::string>> mistakes = {
      {"", "subcommand"},                                  // none given
      {"fly", "fly"},                                      // unknown subcommand
      {"trim --altitud 1000", "--altitud"},                // unknown flag
      {"trim --altitude", "--altitude"},                   // a value missing
      {"trim --altitude high", "high"},                    // not a number
      {"trim --altitude 20000", "20000"},                  // out of range
      {"run", "CAMPAIGN"},                                 // a required argument missing
      {"run campaigns/smoke.toml --threads 0", "0"},       // out of range
      {"run campaigns/smoke.toml --threads many", "many"}, // not an integer
      {"merge a b", "--out"},                              // a required option missing
  };
  for (const auto& [args, says] : mistakes) {
    const Result r = RunIcestab(args);
    EXPECT_EQ(r.exit_code, 1) << "icestab " << args << "\n" << r.out;
    EXPECT_NE(r.out.find(says), std::string::npos) << "icestab " << args << "\n" << r.out;
  }
  EXPECT_EQ(RunIcestab("--help").exit_code, 0);
  EXPECT_EQ(RunIcestab("trim --help").exit_code, 0);
  EXPECT_EQ(RunIcestab("--version").exit_code, 0);
}

// CLI::Range and CLI::PositiveNumber let NaN through (every comparison with NaN is false), and
// infinity is a "positive number": numeric flags take finite numbers only.
TEST(Cli, NonFiniteNumbersAreBadInput) {
  for (const char* args : {"trim --altitude nan", "trim --altitude NaN", "trim --airspeed inf",
                           "trim --airspeed nan", "trim --altitude -inf",
                           "report /nonexistent --step-tolerance nan"}) {
    const Result r = RunIcestab(args);
    EXPECT_EQ(r.exit_code, 1) << args << "\n" << r.out;
    EXPECT_NE(r.out.find("finite"), std::string::npos) << args << "\n" << r.out;
  }
}

// A scenario file none of whose scenarios could be flown (every trim failed): exit 2, each
// scenario's reason printed and its summary.json written.
TEST(Cli, SimulateWhereEveryTrimFailsExitsTwo) {
  const fs::path dir = icestab::testing::TempDir() / "icestab_cli_no_trim";
  fs::remove_all(dir);
  fs::create_directories(dir);
  std::ofstream(dir / "no_trim.toml") << "aircraft = \"campaigns/aircraft/twin_otter.toml\"\n"
                                         "[trim]\nairspeed_mps = 250.0\n"
                                         "[[scenario]]\nname = \"a\"\n"
                                         "[[scenario]]\nname = \"b\"\ncontroller = \"ars_lqr\"\n";
  const Result r = RunIcestab("simulate " + (dir / "no_trim.toml").string() + " --out " +
                              (dir / "out").string());
  EXPECT_EQ(r.exit_code, 2) << r.out;
  EXPECT_NE(r.out.find("throttle"), std::string::npos) << r.out;
  EXPECT_TRUE(fs::exists(dir / "out" / "a" / "summary.json"));
  EXPECT_TRUE(fs::exists(dir / "out" / "b" / "summary.json"));
  // One scenario flown: the file ran (exit 0), the failed one is listed as not ok.
  std::ofstream(dir / "one_trim.toml") << "aircraft = \"campaigns/aircraft/twin_otter.toml\"\n"
                                          "[simulation]\nt_end = 1.0\n"
                                          "[[scenario]]\nname = \"a\"\ntrim.airspeed_mps = 250.0\n"
                                          "[[scenario]]\nname = \"b\"\n";
  const Result one = RunIcestab("simulate " + (dir / "one_trim.toml").string() + " --out " +
                                (dir / "out1").string());
  EXPECT_EQ(one.exit_code, 0) << one.out;
  EXPECT_NE(one.out.find("1 not ok"), std::string::npos) << one.out;
}

// Issue 18: a scenario file without [[scenario]] tables names its one output folder after its
// top-level name; "../x" or an absolute path wrote outside --out.
TEST(Cli, SimulateRefusesANameThatLeavesTheOutputFolder) {
  const fs::path dir = icestab::testing::TempDir() / "icestab_cli_traversal";
  fs::remove_all(dir);
  fs::create_directories(dir / "deep" / "er");
  for (const std::string& name : std::vector<std::string>{"../../escaped", (dir / "absolute").string()}) {
    std::ofstream(dir / "s.toml") << "name = \"" << name << "\"\n"
                                     "aircraft = \"campaigns/aircraft/twin_otter.toml\"\n"
                                     "[simulation]\nt_end = 1.0\n";
    const Result r = RunIcestab("simulate " + (dir / "s.toml").string() + " --out " +
                                (dir / "deep" / "er" / "out").string());
    EXPECT_EQ(r.exit_code, 1) << name << "\n" << r.out;
    EXPECT_NE(r.out.find((dir / "s.toml").string() + ":1:"), std::string::npos) << r.out;
    EXPECT_NE(r.out.find("key 'name'"), std::string::npos) << r.out;
    EXPECT_NE(r.out.find("one folder name"), std::string::npos) << r.out;
  }
  EXPECT_FALSE(fs::exists(dir / "escaped"));
  EXPECT_FALSE(fs::exists(dir / "absolute"));
  EXPECT_FALSE(fs::exists(dir / "deep" / "er" / "out"));
}

// Issue 18: plan flew two whole runs per (variant, N) group, so a valid long campaign hung it,
// and said nothing of a campaign of days or terabytes. It now flies short probes and warns
// above the documented thresholds (docs/campaign-format.md, "Run count").
TEST(Cli, PlanOfALongCampaignEstimatesWithoutFlyingItAndWarns) {
  const fs::path dir = icestab::testing::TempDir() / "icestab_cli_long_plan";
  fs::remove_all(dir);
  fs::create_directories(dir);
  std::ofstream(dir / "long.toml") << "name = \"long\"\n"
                                      "aircraft = \"campaigns/aircraft/twin_otter.toml\"\n"
                                      "[simulation]\nt_end = 100000.0\n"
                                      "[controller]\ntype = \"ars_lqr\"\nsteps = 3\n"
                                      "[initial_conditions]\ncount = 1000000\n"
                                      "h = { distribution = \"uniform\", min = -5.0, max = 5.0 }\n";
  const auto start = std::chrono::steady_clock::now();
  // A whole run of 10^5 s takes minutes: the timeout (exit 124) fails a plan that flies one.
  const Result r = RunShell("timeout 60 " + std::string(ICESTAB_EXE) + " plan " +
                            (dir / "long.toml").string() + " --threads 2");
  const double wall_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  EXPECT_EQ(r.exit_code, 0) << r.out;
  EXPECT_LT(wall_s, 10.0) << r.out;  // two whole runs took 26 s (Dec 2026)
  EXPECT_NE(r.out.find("1000000 runs"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("estimate:"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("warning: the campaign would take about"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("warning: the results store would need about"), std::string::npos)
      << r.out;
  // The smoke campaign: an estimate and no warning.
  const Result smoke = RunIcestab("plan campaigns/smoke.toml --threads 2");
  EXPECT_EQ(smoke.exit_code, 0) << smoke.out;
  EXPECT_NE(smoke.out.find("estimate:"), std::string::npos) << smoke.out;
  EXPECT_EQ(smoke.out.find("warning"), std::string::npos) << smoke.out;
}

// Issue 18: "std::bad_alloc" and "basic_string::_M_create" reached the user with no file or key.
// A frozen.idx claiming a 4.6 EB record makes the reader ask for it; whatever layer refuses it,
// the user reads words and exit 2, not an exception's name.
TEST(Cli, AnImpossibleLengthInAStoreIsNotReportedAsAnExceptionName) {
  const fs::path dir = icestab::testing::TempDir() / "icestab_cli_huge_index";
  fs::remove_all(dir);
  const Result run = RunIcestab("run tests/cli/data/export_small.toml --no-report --threads 2 --out " +
                                (dir / "store").string());
  ASSERT_EQ(run.exit_code, 0) << run.out;
  std::ifstream in(dir / "store" / "frozen.idx");
  std::string header, first, rest, line;
  std::getline(in, header);
  std::getline(in, first);
  while (std::getline(in, line)) rest += line + "\n";
  in.close();
  ASSERT_EQ(header, "run_id,offset,bytes");
  first = first.substr(0, first.rfind(',')) + ",4611686018427387904";  // 2^62 bytes
  std::ofstream(dir / "store" / "frozen.idx") << header << "\n" << first << "\n" << rest;
  for (const std::string command : {"report", "export"}) {
    const Result r = RunIcestab(command + " " + (dir / "store").string() + " --out " +
                                (dir / ("out_" + command)).string());
    EXPECT_EQ(r.exit_code, 2) << command << "\n" << r.out;
    for (const char* raw : {"bad_alloc", "_M_create", "length_error", "basic_string"}) {
      EXPECT_EQ(r.out.find(raw), std::string::npos) << command << "\n" << r.out;
    }
    EXPECT_FALSE(r.out.empty()) << command;
  }
}

}  // namespace

// Issue 18: the store's files were trusted. A deleted frozen.bin or an offset past its end gave
// envelopes of zeros with exit 0, an eigenvalue count was not checked against its record, an
// empty or deleted runs.csv gave "Complete: 0 of 20", duplicated rows "21 of 20", and a
// manifest's runs_total was not checked against its variants. Now `report` and `export` exit 2
// naming the file and what is wrong (docs/results-format.md, "The store's guarantees").
namespace damaged {

std::string Slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

void Spit(const fs::path& p, const std::string& text) {
  std::ofstream(p, std::ios::binary | std::ios::trunc) << text;
}

// frozen.idx's rows as (run_id, offset, bytes).
std::vector<std::array<std::uint64_t, 3>> IndexRows(const fs::path& idx) {
  std::ifstream in(idx);
  std::string line;
  std::getline(in, line);
  std::vector<std::array<std::uint64_t, 3>> rows;
  while (std::getline(in, line)) {
    std::array<std::uint64_t, 3> r{};
    std::sscanf(line.c_str(), "%lu,%lu,%lu", &r[0], &r[1], &r[2]);
    rows.push_back(r);
  }
  return rows;
}

// The offset (in the blob) of the last frozen record of `blob`, walking the documented record
// layout (docs/results-format.md, "Frozen record").
std::size_t LastRecord(const std::string& blob) {
  std::size_t p = 0, last = 0;
  while (p < blob.size()) {
    const auto u8 = [&](std::size_t at) { return static_cast<unsigned char>(blob[p + at]); };
    const std::size_t flags = u8(14);
    last = p;
    p += 48 + 8 * (u8(11) + u8(12)) + ((flags & 1) ? 16 + 8 * u8(13) : 0) + ((flags & 2) ? 120 : 0);
  }
  return last;
}

// The manifest's "status_counts" object as (status, count) in the order written; `at` and `end`
// receive where its entries start and end in `manifest`.
std::vector<std::pair<std::string, long>> StatusCounts(const std::string& manifest,
                                                        std::size_t* at, std::size_t* end) {
  const std::string key = "\"status_counts\": {";
  *at = manifest.find(key);
  if (*at == std::string::npos) return {};
  *at += key.size();
  *end = manifest.find('}', *at);
  const std::string body = manifest.substr(*at, *end - *at);
  std::vector<std::pair<std::string, long>> counts;
  const std::regex entry("\"([a-z_]+)\": (-?[0-9]+)");
  for (auto it = std::sregex_iterator(body.begin(), body.end(), entry); it != std::sregex_iterator();
       ++it) {
    counts.emplace_back((*it)[1], std::stol((*it)[2]));
  }
  return counts;
}

// Rewrites the manifest's status_counts with `counts` (the writer's layout).
void SetStatusCounts(const fs::path& d, const std::vector<std::pair<std::string, long>>& counts) {
  std::string m = Slurp(d / "manifest.json");
  std::size_t at = 0, end = 0;
  StatusCounts(m, &at, &end);
  std::string body = "\n";
  for (std::size_t i = 0; i < counts.size(); ++i) {
    body += "    \"" + counts[i].first + "\": " + std::to_string(counts[i].second) +
            (i + 1 < counts.size() ? ",\n" : "\n");
  }
  m.replace(at, end - at, body + "  ");
  Spit(d / "manifest.json", m);
}

}  // namespace damaged

TEST(Cli, ReportAndExportRefuseAStoreWhoseFilesDisagree) {
  using namespace damaged;
  const fs::path dir = icestab::testing::TempDir() / "icestab_cli_damaged";
  fs::remove_all(dir);
  const fs::path store = dir / "store";
  const Result run = RunIcestab("run tests/cli/data/export_small.toml --no-report --threads 2 --out " +
                                store.string());
  ASSERT_EQ(run.exit_code, 0) << run.out;
  ASSERT_EQ(RunIcestab("report " + store.string() + " --out " + (dir / "ok").string()).exit_code, 0);
  const auto rows = IndexRows(store / "frozen.idx");
  ASSERT_GE(rows.size(), 2u);
  std::size_t at = 0, end = 0;
  const auto status_counts = StatusCounts(Slurp(store / "manifest.json"), &at, &end);
  ASSERT_EQ(status_counts.size(), 2u);  // ok and trim_failed (no_trim's runs)
  ASSERT_EQ(status_counts[1].first, "trim_failed");
  struct Case {
    std::string name;
    std::function<void(const fs::path&)> damage;
    std::string file;  // named in the message
    std::string says;
  };
  const std::vector<Case> cases = {
      {"no_frozen_bin", [](const fs::path& d) { fs::remove(d / "frozen.bin"); }, "frozen.bin",
       "is missing, but"},
      {"no_frozen_idx", [](const fs::path& d) { fs::remove(d / "frozen.idx"); }, "frozen.idx",
       "is missing, but"},
      {"offset_past_end",
       [&rows](const fs::path& d) {
         std::string idx = Slurp(d / "frozen.idx");
         const std::string last = std::to_string(rows.back()[0]) + "," +
                                  std::to_string(rows.back()[1]) + ",";
         idx.replace(idx.rfind(last), last.size(),
                     std::to_string(rows.back()[0]) + "," +
                         std::to_string(fs::file_size(d / "frozen.bin") + 4096) + ",");
         Spit(d / "frozen.idx", idx);
       },
       "frozen.idx", "the records before it end at"},
      {"eigenvalue_count",
       [&rows](const fs::path& d) {
         // The first run's last record claims 255 closed-loop eigenvalues: past its run's bytes.
         std::string bin = Slurp(d / "frozen.bin");
         const std::string blob = bin.substr(rows[0][1], rows[0][2]);
         bin[rows[0][1] + LastRecord(blob) + 12] = static_cast<char>(255);
         Spit(d / "frozen.bin", bin);
       },
       "frozen.bin", "is damaged: record"},
      {"empty_runs_csv", [](const fs::path& d) { Spit(d / "runs.csv", ""); }, "runs.csv",
       "is empty"},
      {"no_runs_csv", [](const fs::path& d) { fs::remove(d / "runs.csv"); }, "runs.csv",
       "is missing, but"},
      {"header_only_runs_csv",
       [](const fs::path& d) {
         const std::string runs = Slurp(d / "runs.csv");
         Spit(d / "runs.csv", runs.substr(0, runs.find('\n') + 1));
       },
       "runs.csv", "has 0 rows, but"},
      {"duplicated_row",
       [](const fs::path& d) {
         const std::string runs = Slurp(d / "runs.csv");
         const std::size_t second = runs.find("\n1,") + 1, third = runs.find("\n2,") + 1;
         Spit(d / "runs.csv", runs.substr(0, third) + runs.substr(second, third - second) +
                                  runs.substr(third));
       },
       "runs.csv", "run 1 again (a duplicated row)"},
      {"runs_total",
       [](const fs::path& d) {
         std::string m = Slurp(d / "manifest.json");
         for (const char* key : {"\"runs_total\": 20", "\"runs_done\": 20"}) {
           const std::size_t at = m.find(key);
           ASSERT_NE(at, std::string::npos) << key;
           m.replace(at + std::string(key).size() - 2, 2, "16");
         }
         Spit(d / "manifest.json", m);
       },
       "manifest.json", "make 20 runs"},
      // The manifest's status_counts against runs.csv's statuses (issue 18: a store whose
      // files disagree is never reported as complete).
      {"status_counts_moved",  // one run moved from the first status to the second: same total
       [&status_counts](const fs::path& d) {
         auto moved = status_counts;
         --moved[0].second;
         ++moved[1].second;
         SetStatusCounts(d, moved);
       },
       "manifest.json", "status_counts say"},
      {"status_counts_total",  // one run more than runs_done
       [&status_counts](const fs::path& d) {
         auto more = status_counts;
         ++more[0].second;
         SetStatusCounts(d, more);
       },
       "manifest.json", "status_counts add up to 21 runs, but runs_done is 20"},
      {"status_counts_unknown",  // a status runs.csv has no run of
       [&status_counts](const fs::path& d) {
         auto other = status_counts;
         other[1].first = "diverged";
         SetStatusCounts(d, other);
       },
       "manifest.json", "status_counts say"},
      {"runs_csv_status",  // a trim_failed row relabelled, the manifest unchanged
       [](const fs::path& d) {
         std::string runs = Slurp(d / "runs.csv");
         const std::size_t first = runs.find(",trim_failed,");
         ASSERT_NE(first, std::string::npos);
         runs.replace(first, 13, ",diverged,");
         Spit(d / "runs.csv", runs);
       },
       "runs.csv", "has diverged 1"},
  };
  for (const Case& c : cases) {
    const fs::path d = dir / c.name;
    fs::copy(store, d, fs::copy_options::recursive);
    c.damage(d);
    for (const std::string command : {"report", "export"}) {
      const Result r = RunIcestab(command + " " + d.string() + " --out " +
                                  (dir / (c.name + "_" + command + (command == "export" ? ".h5" : ""))).string());
      EXPECT_EQ(r.exit_code, 2) << c.name << ": " << command << "\n" << r.out;
      EXPECT_NE(r.out.find((d / c.file).string()), std::string::npos)
          << c.name << ": " << command << "\n" << r.out;
      EXPECT_NE(r.out.find(c.says), std::string::npos) << c.name << ": " << command << "\n" << r.out;
    }
  }
}

// Issue 18: an existing plain folder (not a store) given as --out had its runs.csv overwritten
// silently. It is refused (exit 2), its files untouched; an empty folder is used.
TEST(Cli, RunIntoAPlainFolderWithFilesIsRefused) {
  const fs::path dir = icestab::testing::TempDir() / "icestab_cli_plain_folder";
  fs::remove_all(dir);
  fs::create_directories(dir / "empty");
  std::ofstream(dir / "runs.csv") << "my own table\n";
  const Result r = RunIcestab("run campaigns/smoke.toml --no-report --threads 2 --out " +
                              dir.string());
  EXPECT_EQ(r.exit_code, 2) << r.out;
  EXPECT_NE(r.out.find(dir.string() + " is a folder with files in it but not an icestab results "
                                      "store"),
            std::string::npos)
      << r.out;
  std::ifstream in(dir / "runs.csv");
  std::string line;
  std::getline(in, line);
  EXPECT_EQ(line, "my own table");
  EXPECT_FALSE(fs::exists(dir / "manifest.json"));
  EXPECT_FALSE(fs::exists(dir / "journal.bin"));
  const Result empty = RunIcestab("run campaigns/smoke.toml --no-report --threads 2 --out " +
                                  (dir / "empty").string());
  EXPECT_EQ(empty.exit_code, 0) << empty.out;
}
