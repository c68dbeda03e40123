// SPDX-License-Identifier: GPL-3.0-or-later
// The campaign engine and results store: determinism across thread counts, replay of a run
// from its id, SIGKILL at several points then resume, a torn final record, a changed campaign,
// failure isolation, partial stores.
#include "icestab/campaign/engine.hpp"

#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <optional>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include <gtest/gtest.h>

#include "support/temp_dir.hpp"
#include <nlohmann/json.hpp>

#include "icestab/campaign/results_store.hpp"
#include "icestab/campaign/run_execution.hpp"
#include "icestab/common/csv.hpp"

namespace icestab {
namespace {

namespace fs = std::filesystem;
const fs::path kSource(ICESTAB_SOURCE_DIR);

std::string Slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// This test process's own folder (removed at exit), so that concurrent test runs do not collide.
const fs::path& Root() { return icestab::testing::TempDir(); }

fs::path Fresh(const std::string& name) {
  const fs::path p = Root() / name;
  fs::remove_all(p);
  return p;
}

// A campaign of 160 full 100 s runs (~10 ms each, ~1 s on 2 threads; with `ltv`, the
// time-varying analysis along every run, ~20 ms each): long enough to be killed mid-way.
fs::path KillableCampaign(bool ltv = false) {
  const fs::path p = Root() / (ltv ? "killable_ltv.toml" : "killable.toml");
  std::ofstream(p) << "name = \"killable\"\n"
                      "aircraft = \"" << (kSource / "campaigns/aircraft/twin_otter.toml").string()
                   << "\"\nseed = 5\n[reference]\nh_ref = 1800.0\n"
                      "[icing]\nkappa = [1.0, 3.0]\n"
                      "[controller]\ntype = \"ars_lqr\"\nsteps = [3, 20]\n"
                      "[initial_conditions]\ncount = 40\n"
                      "h = { distribution = \"uniform\", min = -5.0, max = 5.0 }\n"
                      "alpha_deg = { distribution = \"normal\", sigma = 0.2 }\n"
                      "[record]\nfrozen = \"all\"\ntimeseries = \"first\"\ntimeseries_count = 3\n"
                   << (ltv ? "[analysis]\nltv = true\n" : "");
  return p;
}

// Starts `icestab run FILE --out DIR --threads 2` in a child process (fork + exec: no OpenMP
// state crosses the fork), its output discarded.
pid_t SpawnRun(const fs::path& file, const fs::path& dir) {
  const pid_t pid = fork();
  if (pid == 0) {
    const int devnull = ::open("/dev/null", O_WRONLY);
    ::dup2(devnull, 1);
    ::dup2(devnull, 2);
    ::execl(ICESTAB_EXE, ICESTAB_EXE, "run", file.c_str(), "--out", dir.c_str(), "--threads",
            "2", static_cast<char*>(nullptr));
    _exit(127);
  }
  return pid;
}

// How many whole records DIR/journal.bin holds, walking the documented headers
// (docs/results-format.md, "Journal record": "ISJR" 28 bytes, "ISJ2" 32 bytes, then the
// payload) without checking CRCs: cheap enough to poll while a child writes it.
std::int64_t JournaledRecords(const fs::path& dir) {
  std::ifstream in(dir / "journal.bin", std::ios::binary);
  if (!in) return 0;
  std::int64_t records = 0;
  std::uint64_t p = 0;
  for (;;) {
    unsigned char h[32];
    in.seekg(static_cast<std::streamoff>(p));
    if (!in.read(reinterpret_cast<char*>(h), 28)) return records;
    const auto u32 = [&h](int at) {
      return static_cast<std::uint64_t>(h[at]) | static_cast<std::uint64_t>(h[at + 1]) << 8 |
             static_cast<std::uint64_t>(h[at + 2]) << 16 |
             static_cast<std::uint64_t>(h[at + 3]) << 24;
    };
    std::uint64_t header = 28, payload = u32(12) + u32(16) + u32(20);
    if (std::memcmp(h, "ISJ2", 4) == 0) {
      if (!in.read(reinterpret_cast<char*>(h + 28), 4)) return records;
      header = 32;
      payload += u32(24);
    } else if (std::memcmp(h, "ISJR", 4) != 0) {
      return records;
    }
    in.seekg(0, std::ios::end);
    const std::uint64_t size = static_cast<std::uint64_t>(in.tellg());
    if (p + header + payload > size) return records;
    p += header + payload;
    ++records;
  }
}

// The readiness handshake of the signal tests: waits until the child `pid` has journaled at
// least `records` runs (fixed delays were flaky on a loaded machine and under AddressSanitizer,
// 3 to 5 times slower). False, with the reason in *why, when the child exits first or after
// kSignalTestTimeout.
constexpr std::chrono::seconds kSignalTestTimeout{300};
bool WaitForJournal(const fs::path& dir, pid_t pid, std::int64_t records, std::string* why) {
  const auto deadline = std::chrono::steady_clock::now() + kSignalTestTimeout;
  for (;;) {
    const std::int64_t n = JournaledRecords(dir);
    if (n >= records) return true;
    int status = 0;
    if (::waitpid(pid, &status, WNOHANG) == pid) {
      *why = "the child exited (status " + std::to_string(status) + ") after " +
             std::to_string(n) + " journaled runs, before " + std::to_string(records);
      return false;
    }
    if (std::chrono::steady_clock::now() > deadline) {
      *why = std::to_string(n) + " journaled runs after " +
             std::to_string(kSignalTestTimeout.count()) + " s, waiting for " +
             std::to_string(records);
      return false;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
}

CampaignOutcome RunInto(const Campaign& c, const fs::path& out, int threads, bool resume = false) {
  EngineOptions o;
  o.out = out;
  o.threads = threads;
  o.resume = resume;
  return RunCampaign(c, o);
}

TEST(Engine, OneAndTwoThreadsGiveIdenticalBytes) {
  const Campaign c = LoadCampaign(kSource / "campaigns/smoke.toml");
  const fs::path a = Fresh("t1"), b = Fresh("t2");
  const CampaignOutcome ra = RunInto(c, a, 1);
  const CampaignOutcome rb = RunInto(c, b, 2);
  ASSERT_TRUE(ra.complete && rb.complete);
  EXPECT_EQ(ra.done, 16);
  EXPECT_EQ(Slurp(a / "runs.csv"), Slurp(b / "runs.csv"));
  EXPECT_EQ(Slurp(a / "frozen.bin"), Slurp(b / "frozen.bin"));
  EXPECT_EQ(Slurp(a / "frozen.idx"), Slurp(b / "frozen.idx"));
  EXPECT_EQ(Slurp(a / "timeseries/run_00000001.csv"), Slurp(b / "timeseries/run_00000001.csv"));
  EXPECT_FALSE(Slurp(a / "frozen.bin").empty());
}

TEST(Engine, TwoControllersArePairedDeterministicAndKeepTheirDiagnostics) {
  const Campaign c = LoadCampaign(kSource / "campaigns/smoke_comparison.toml");
  ASSERT_EQ(c.variants.size(), 2u);
  EXPECT_EQ(ControllerName(c.variants[0].scenario.controller), "ars_lqr");
  EXPECT_EQ(ControllerName(c.variants[1].scenario.controller), "an_ndi");
  const fs::path a = Fresh("cmp1"), b = Fresh("cmp2");
  ASSERT_TRUE(RunInto(c, a, 1).complete);
  ASSERT_TRUE(RunInto(c, b, 2).complete);
  EXPECT_EQ(Slurp(a / "runs.csv"), Slurp(b / "runs.csv"));
  EXPECT_EQ(Slurp(a / "frozen.bin"), Slurp(b / "frozen.bin"));
  // Initial condition 0 of every variant and κ is recorded (timeseries = "first_ics"): runs
  // 0 and 4 (ARS-LQR, κ = 1 and 3) and 8 and 12 (AN-NDI), the AN-NDI ones with diagnostics.
  for (const char* id : {"00000000", "00000004", "00000008", "00000012"}) {
    EXPECT_TRUE(fs::exists(a / "timeseries" / ("run_" + std::string(id) + ".csv"))) << id;
  }
  EXPECT_FALSE(fs::exists(a / "timeseries" / "run_00000001.csv"));
  EXPECT_FALSE(fs::exists(a / "diagnostics" / "run_00000000.csv"));
  const std::string diag = Slurp(a / "diagnostics" / "run_00000008.csv");
  EXPECT_EQ(diag.rfind("t,e_a_u,e_a_w,e_a_q,", 0), 0u);
  EXPECT_EQ(diag, Slurp(b / "diagnostics" / "run_00000008.csv"));
  const ResultsReader store(a);
  for (const RunRow& r : store.runs()) {
    EXPECT_EQ(r.controller, r.run_id < 8 ? "ars_lqr" : "an_ndi");
    EXPECT_EQ(r.status, "ok") << r.run_id << " " << r.message;
    if (r.controller == "an_ndi") {
      EXPECT_TRUE(std::isnan(r.min_certificate_margin));  // no frozen-time design
      EXPECT_TRUE(store.Frozen(r.run_id).empty());
      EXPECT_GT(r.max_weight_norm, 0.0);
    } else {
      EXPECT_GT(r.min_certificate_margin, 0.0);
      EXPECT_TRUE(std::isnan(r.max_weight_norm));
    }
  }
}

TEST(Engine, CoupledSpectrumReachesTheRunsTable) {
  std::string text = Slurp(kSource / "campaigns/smoke.toml");
  text.replace(text.find("t_end = 30.0"), 12, "t_end = 30.0\ncoupled_spectrum = true");
  text.replace(text.find("campaigns/aircraft"), 18, (kSource / "campaigns/aircraft").string());
  const fs::path file = Fresh("coupled.toml");
  std::ofstream(file) << text;
  const Campaign c = LoadCampaign(file);
  const fs::path dir = Fresh("coupled");
  ASSERT_TRUE(RunInto(c, dir, 2).complete);
  const ResultsReader store(dir);
  for (const RunRow& r : store.runs()) {
    ASSERT_EQ(r.status, "ok") << r.run_id;
    EXPECT_TRUE(std::isfinite(r.max_coupled_abscissa)) << r.run_id;
    EXPECT_LT(r.max_coupled_abscissa, 0.0) << r.run_id;  // the smoke climbs are stable
  }
  // Off (the default): not computed, nan.
  const Campaign plain = LoadCampaign(kSource / "campaigns/smoke.toml");
  EXPECT_TRUE(std::isnan(ExecuteRun(plain, DescribeRun(plain, 0)).row.max_coupled_abscissa));
}

TEST(Engine, ARunReplayedAloneReproducesItsRow) {
  const Campaign c = LoadCampaign(kSource / "campaigns/smoke.toml");
  const fs::path a = Fresh("replay");
  RunInto(c, a, 2);
  std::istringstream rows(Slurp(a / "runs.csv"));
  std::string line;
  std::getline(rows, line);
  for (std::int64_t id = 0; std::getline(rows, line); ++id) {
    const RunOutput out = ExecuteRun(c, DescribeRun(c, id));
    EXPECT_EQ(FormatRunRow(out.row), line + "\n") << "run " << id;
  }
}

TEST(Engine, InitialConditionsArePairedAcrossKappaAndSteps) {
  const Campaign c = LoadCampaign(kSource / "campaigns/smoke.toml");
  for (std::int64_t id = 0; id < c.run_count; ++id) {
    const RunSpec r = DescribeRun(c, id);
    const RunSpec first = DescribeRun(c, r.ic_index);  // κ index 0, N index 0
    EXPECT_EQ(r.delta, first.delta) << id;
  }
  EXPECT_NE(DescribeRun(c, 0).delta, DescribeRun(c, 1).delta);
}

// `icestab run FILE` in a child process, killed with SIGKILL at several moments, then resumed
// here; each resumed store must equal, byte for byte, an uninterrupted run in `files`.
void ExpectKilledRunsResumeToTheSameBytes(const fs::path& file, const std::string& name,
                                          const std::vector<std::string>& files) {
  const Campaign c = LoadCampaign(file);
  const fs::path reference = Fresh(name + "_uninterrupted");
  ASSERT_TRUE(RunInto(c, reference, 2).complete);
  for (const std::string& f : files) ASSERT_FALSE(Slurp(reference / f).empty()) << f;
  // Killed once the journal holds k records (k = 0: as soon as the store exists), whatever
  // the machine's speed; each kill lands mid-campaign (the child journals on after k).
  int killed_midway = 0;
  for (const std::int64_t k : {std::int64_t{0}, std::int64_t{10}, c.run_count / 4,
                               c.run_count / 2}) {
    const fs::path dir = Fresh(name + "_killed_at_" + std::to_string(k));
    const pid_t pid = SpawnRun(file, dir);
    ASSERT_GE(pid, 0);
    std::string why;
    if (k == 0) {
      const auto deadline = std::chrono::steady_clock::now() + kSignalTestTimeout;
      while (!fs::exists(dir / "manifest.json") && std::chrono::steady_clock::now() < deadline) {
        std::this_thread::sleep_for(std::chrono::milliseconds(1));
      }
    } else if (!WaitForJournal(dir, pid, k, &why)) {
      ::kill(pid, SIGKILL);
      ::waitpid(pid, nullptr, 0);
      FAIL() << why;
    }
    ::kill(pid, SIGKILL);
    int status = 0;
    ::waitpid(pid, &status, 0);
    ASSERT_TRUE(WIFSIGNALED(status)) << "the child ended before the kill at " << k << " runs";
    ASSERT_TRUE(fs::exists(dir / "campaign.toml")) << k;
    const JournalScan before = ScanJournal(dir, false);
    EXPECT_GE(static_cast<std::int64_t>(before.entries.size()), k);
    if (static_cast<std::int64_t>(before.entries.size()) < c.run_count) ++killed_midway;
    const CampaignOutcome r = RunInto(c, dir, 2, /*resume=*/true);
    ASSERT_TRUE(r.complete);
    for (const std::string& f : files) {
      EXPECT_EQ(Slurp(dir / f), Slurp(reference / f)) << f << " killed at " << k << " runs";
    }
  }
  EXPECT_EQ(killed_midway, 4) << "a kill did not interrupt the campaign";
}

TEST(Engine, KilledCampaignResumesToTheUninterruptedBytes) {
  ExpectKilledRunsResumeToTheSameBytes(KillableCampaign(), "plain", {"runs.csv", "frozen.bin"});
  // Without the time-varying analysis there are no window series.
  EXPECT_FALSE(fs::exists(Root() / "plain_uninterrupted" / "ltv_windows.bin"));
  EXPECT_FALSE(ResultsReader(Root() / "plain_uninterrupted").has_ltv_windows());
}

TEST(Engine, KilledCampaignWithWindowSeriesResumesToTheUninterruptedBytes) {
  // With analysis.ltv every run's window series is journaled with its row and rewritten into
  // ltv_windows.bin / ltv_windows.idx: the same bytes after kills and resumes.
  ExpectKilledRunsResumeToTheSameBytes(
      KillableCampaign(/*ltv=*/true), "ltv",
      {"runs.csv", "frozen.bin", "frozen.idx", "ltv_windows.bin", "ltv_windows.idx"});
  const ResultsReader store(Root() / "ltv_uninterrupted");
  ASSERT_TRUE(store.has_ltv_windows());
  for (const RunRow& r : store.runs()) {
    const std::optional<std::vector<LtvWindow>> w = store.LtvWindows(r.run_id);
    ASSERT_TRUE(w.has_value()) << r.run_id;
    // 100 s, 10 s windows every 1 s: starts 0 … 90 s (fewer for a run that stopped early).
    if (r.status == "ok") {
      EXPECT_EQ(w->size(), 91u) << r.run_id;
    }
    EXPECT_LE(w->size(), 91u) << r.run_id;
  }
}

TEST(Engine, InterruptStopsCleanlyWithAResumableStore) {
  // SIGINT (Ctrl-C): runs in flight finish, the store is finalized as partial, exit code 3.
  const fs::path file = KillableCampaign();
  const Campaign c = LoadCampaign(file);
  const fs::path reference = Fresh("sigint_reference"), dir = Fresh("sigint");
  ASSERT_TRUE(RunInto(c, reference, 2).complete);
  const pid_t pid = SpawnRun(file, dir);
  ASSERT_GE(pid, 0);
  std::string why;
  if (!WaitForJournal(dir, pid, 20, &why)) {
    ::kill(pid, SIGKILL);
    ::waitpid(pid, nullptr, 0);
    FAIL() << why;
  }
  ::kill(pid, SIGINT);
  int status = 0;
  ::waitpid(pid, &status, 0);
  ASSERT_TRUE(WIFEXITED(status));
  ASSERT_EQ(WEXITSTATUS(status), 3) << "the campaign finished before the interrupt";
  const ResultsReader partial(dir);
  EXPECT_FALSE(partial.complete());
  EXPECT_GT(partial.runs().size(), 0u);
  EXPECT_LT(partial.runs().size(), static_cast<std::size_t>(c.run_count));
  EXPECT_FALSE(ScanJournal(dir, false).torn_tail);  // a clean stop leaves no torn record
  ASSERT_TRUE(RunInto(c, dir, 1, /*resume=*/true).complete);
  EXPECT_EQ(Slurp(dir / "runs.csv"), Slurp(reference / "runs.csv"));
}

// `icestab run ...` and its combined stdout and stderr, in a shell.
std::pair<int, std::string> RunCommand(const std::string& args) {
  const std::string cmd = std::string(ICESTAB_EXE) + " " + args + " 2>&1";
  FILE* pipe = ::popen(cmd.c_str(), "r");
  std::string out;
  char buf[4096];
  while (std::size_t n = std::fread(buf, 1, sizeof buf, pipe)) out.append(buf, n);
  const int status = ::pclose(pipe);
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, out};
}

TEST(Engine, TheReportOfAPartialStoreNamesTheMissingRuns) {
  // Issue 18: `report` states exactly what is missing. The smoke campaign stopped after its
  // first 5 runs (one thread: runs 0 … 4): the report is PARTIAL and names runs 5–15.
  const Campaign c = LoadCampaign(kSource / "campaigns/smoke.toml");
  const fs::path dir = Fresh("partial_report");
  EngineOptions o;
  o.out = dir;
  o.threads = 1;
  o.stop_after = 5;
  ASSERT_FALSE(RunCampaign(c, o).complete);
  const auto [code, out] = RunCommand("report " + dir.string());
  EXPECT_EQ(code, 0) << out;
  const std::string md = Slurp(dir / "report" / "report.md");
  EXPECT_NE(md.find("PARTIAL RESULTS: 5 of 16 runs done; missing: runs 5–15 (11 runs)"),
            std::string::npos)
      << md.substr(0, 400);
  EXPECT_NE(Slurp(dir / "report" / "index.html").find("missing: runs 5–15 (11 runs)"),
            std::string::npos);
}

TEST(Engine, ASecondWriterOfAStoreIsRefusedNamingTheHoldersPid) {
  // Issue 18: two `run`s into one folder shared temporary file names, failed on renames with
  // mixed exit codes and once left the manifest at 1437 of 2400. The store's lock (DIR/.lock,
  // flock) makes the second exit 2, naming the first's pid.
  const fs::path file = KillableCampaign();
  const Campaign c = LoadCampaign(file);
  const fs::path dir = Fresh("locked");
  const pid_t pid = SpawnRun(file, dir);
  ASSERT_GE(pid, 0);
  std::string why;
  if (!WaitForJournal(dir, pid, 1, &why)) {
    ::kill(pid, SIGKILL);
    ::waitpid(pid, nullptr, 0);
    FAIL() << why;
  }
  const std::string holder = "pid " + std::to_string(pid);
  for (const char* flags : {" --resume", ""}) {
    const auto [code, out] = RunCommand("run " + file.string() + flags +
                                        " --threads 1 --no-report --out " + dir.string());
    EXPECT_EQ(code, 2) << flags << "\n" << out;
    EXPECT_NE(out.find(holder), std::string::npos) << flags << "\n" << out;
    EXPECT_NE(out.find((dir / ".lock").string()), std::string::npos) << flags << "\n" << out;
  }
  try {
    RunInto(c, dir, 1, /*resume=*/true);
    ADD_FAILURE() << "a second writer was let in";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(holder), std::string::npos) << e.what();
  }
  ::kill(pid, SIGKILL);
  ::waitpid(pid, nullptr, 0);
  // The holder gone (however it ended), the lock is free: the store resumes to its end.
  EXPECT_EQ(Slurp(dir / ".lock"), std::to_string(pid) + "\n");
  ASSERT_TRUE(RunInto(c, dir, 2, /*resume=*/true).complete);
}

// Starts `icestab ARGS...` in a child process, stdout and stderr to `log`, with
// ICESTAB_PYTHON=`python` when given (the report's figure script interpreter).
pid_t SpawnIcestab(const std::vector<std::string>& args, const fs::path& log,
                   const std::string& python = "") {
  std::vector<std::string> argv_text = {ICESTAB_EXE};
  argv_text.insert(argv_text.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (std::string& a : argv_text) argv.push_back(a.data());
  argv.push_back(nullptr);
  const std::string log_path = log.string();
  const pid_t pid = fork();
  if (pid == 0) {
    const int fd = ::open(log_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    ::dup2(fd, 1);
    ::dup2(fd, 2);
    if (!python.empty()) ::setenv("ICESTAB_PYTHON", python.c_str(), 1);
    ::execv(ICESTAB_EXE, argv.data());
    _exit(127);
  }
  return pid;
}

// Waits (kSignalTestTimeout at most) until `file` exists and contains `text`.
bool WaitForText(const fs::path& file, const std::string& text) {
  const auto deadline = std::chrono::steady_clock::now() + kSignalTestTimeout;
  while (std::chrono::steady_clock::now() < deadline) {
    if (Slurp(file).find(text) != std::string::npos) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  return false;
}

// Whether process `pid` is gone (or a zombie no one has reaped yet).
bool Gone(pid_t pid) {
  if (::kill(pid, 0) != 0) return true;
  const std::string stat = Slurp("/proc/" + std::to_string(pid) + "/stat");
  const std::size_t paren = stat.rfind(')');
  return paren == std::string::npos || stat.substr(paren + 2, 1) == "Z";
}

bool GoneWithin(pid_t pid, std::chrono::seconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (!Gone(pid)) {
    if (std::chrono::steady_clock::now() > deadline) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return true;
}

TEST(Engine, SecondInterruptStopsAtOnceAndTheStoreStaysResumable) {
  // Issue 18: a second Ctrl-C was ignored while a long run finished (~60 s). Two runs of
  // 10^5 s (seconds each, minutes under AddressSanitizer): after the first SIGINT the child
  // says it finishes the runs in flight; the second stops it at once, exit 130, no run
  // finished, the journal without a torn record and the store resumable.
  const fs::path file = Root() / "long_runs.toml";
  std::ofstream(file) << "name = \"long_runs\"\naircraft = \""
                      << (kSource / "campaigns/aircraft/twin_otter.toml").string()
                      << "\"\n[simulation]\nt_end = 100000.0\n[icing]\nkappa = [1.0]\n"
                         "[controller]\ntype = \"ars_lqr\"\n[initial_conditions]\ncount = 2\n"
                         "h = { distribution = \"uniform\", min = -5.0, max = 5.0 }\n"
                         "[record]\nfrozen = \"none\"\n";
  const fs::path dir = Fresh("second_interrupt"), log = Root() / "second_interrupt.log";
  const pid_t pid = SpawnIcestab({"run", file.string(), "--out", dir.string(), "--threads", "2",
                                  "--no-report"},
                                 log);
  ASSERT_GE(pid, 0);
  // The manifest is written after the handlers are installed, before the first run starts.
  const auto deadline = std::chrono::steady_clock::now() + kSignalTestTimeout;
  while (!fs::exists(dir / "manifest.json") && std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  ASSERT_TRUE(fs::exists(dir / "manifest.json")) << Slurp(log);
  ::kill(pid, SIGINT);
  const bool said = WaitForText(log, "finishing the runs in flight");
  ::kill(pid, SIGINT);
  int status = 0;
  ::waitpid(pid, &status, 0);
  ASSERT_TRUE(said) << Slurp(log);
  ASSERT_TRUE(WIFEXITED(status)) << Slurp(log);
  EXPECT_EQ(WEXITSTATUS(status), 130) << Slurp(log);
  EXPECT_NE(Slurp(log).find("stopping at once"), std::string::npos) << Slurp(log);
  const JournalScan scan = ScanJournal(dir, false);
  EXPECT_EQ(scan.entries.size(), 0u) << "a run finished: the stop was not at once";
  EXPECT_FALSE(scan.torn_tail);
  // Resumable: a resume opens it (and here stops before its first run).
  std::atomic<bool> stop{true};
  EngineOptions o;
  o.out = dir;
  o.resume = true;
  o.stop = &stop;
  const CampaignOutcome r = RunCampaign(LoadCampaign(file), o);
  EXPECT_EQ(r.done, 0);
  EXPECT_FALSE(r.complete);
}

TEST(Engine, InterruptingTheReportExits130AndKillingItEndsTheFigureScript) {
  // Issue 18: Ctrl-C during the report step exited 0 with the figures lost, and killing
  // `report` left its Python child running. The figure script here is a stand-in that says its
  // pid and sleeps (ICESTAB_PYTHON), so that the signal lands while it runs.
  const Campaign c = LoadCampaign(kSource / "campaigns/smoke.toml");
  const fs::path store = Fresh("report_interrupted");
  ASSERT_TRUE(RunInto(c, store, 2).complete);
  const fs::path fake = Root() / "fake_python.sh", pid_file = Root() / "fake_python.pid";
  std::ofstream(fake) << "#!/bin/sh\necho $$ > " << pid_file.string() << "\nexec sleep 120\n";
  fs::permissions(fake, fs::perms::owner_all);
  // (1) SIGINT to `icestab report` and (2) to `icestab run` in its report step: exit 130, the
  // report said incomplete, the script ended; (3) SIGKILL to `icestab report`: the script ends.
  const std::vector<std::pair<std::vector<std::string>, int>> cases = {
      {{"report", store.string(), "--out", (Root() / "report_int").string()}, SIGINT},
      {{"run", (kSource / "campaigns/smoke.toml").string(), "--threads", "2", "--out",
        Fresh("run_report_int").string()},
       SIGINT},
      {{"report", store.string(), "--out", (Root() / "report_kill").string()}, SIGKILL}};
  for (const auto& [args, signal] : cases) {
    fs::remove(pid_file);
    const fs::path log = Root() / "report_signal.log";
    const pid_t pid = SpawnIcestab(args, log, fake.string());
    ASSERT_GE(pid, 0);
    const bool started = WaitForText(pid_file, "\n");
    const pid_t script = started ? static_cast<pid_t>(std::stol(Slurp(pid_file))) : 0;
    ::kill(pid, signal);
    int status = 0;
    ::waitpid(pid, &status, 0);
    ASSERT_TRUE(started) << args[0] << "\n" << Slurp(log);
    if (signal == SIGKILL) {
      EXPECT_TRUE(WIFSIGNALED(status));
    } else {
      ASSERT_TRUE(WIFEXITED(status)) << args[0] << "\n" << Slurp(log);
      EXPECT_EQ(WEXITSTATUS(status), 130) << args[0] << "\n" << Slurp(log);
      EXPECT_NE(Slurp(log).find("is incomplete"), std::string::npos) << args[0] << "\n"
                                                                     << Slurp(log);
    }
    EXPECT_TRUE(GoneWithin(script, std::chrono::seconds(30)))
        << args[0] << ": the figure script " << script << " outlived icestab";
    if (!Gone(script)) ::kill(script, SIGKILL);
  }
}

// The offsets of the whole records of DIR/journal.bin (the documented headers, as
// JournaledRecords walks them).
std::vector<std::uint64_t> RecordOffsets(const fs::path& dir) {
  const std::string j = Slurp(dir / "journal.bin");
  std::vector<std::uint64_t> offsets;
  std::uint64_t p = 0;
  const auto u32 = [&j](std::uint64_t at) {
    std::uint32_t v = 0;
    std::memcpy(&v, j.data() + at, 4);
    return static_cast<std::uint64_t>(v);
  };
  while (p + 28 <= j.size()) {
    const bool two = j.compare(p, 4, "ISJ2") == 0;
    const std::uint64_t n = (two ? 32 : 28) + u32(p + 12) + u32(p + 16) + u32(p + 20) +
                            (two ? u32(p + 24) : 0);
    offsets.push_back(p);
    p += n;
  }
  return offsets;
}

TEST(Engine, CorruptionMidJournalSkipsOnlyTheBadRecordAndRedoesItsRun) {
  // Issue 18: one bad byte mid-journal discarded every later record, called a "torn final
  // record". The scan now resynchronises on the next record whose CRC checks: only the bad
  // record's run is redone, and the store ends as the uninterrupted one, byte for byte.
  const fs::path file = kSource / "campaigns/smoke.toml";
  const Campaign c = LoadCampaign(file);
  const fs::path reference = Fresh("mid_ref");
  ASSERT_TRUE(RunInto(c, reference, 1).complete);
  struct Case {
    std::string name;
    std::size_t at;  // byte of the middle record flipped: its payload, or its magic
    std::string says;
  };
  for (const Case& k : {Case{"payload", 100, "(1 corrupted journal record skipped; its run is redone)"},
                        Case{"magic", 1, "damaged journal region of"}}) {
    const fs::path dir = Fresh("mid_" + k.name);
    fs::copy(reference, dir, fs::copy_options::recursive);
    const std::vector<std::uint64_t> offsets = RecordOffsets(dir);
    ASSERT_EQ(offsets.size(), 16u);
    std::string journal = Slurp(dir / "journal.bin");
    journal[offsets[8] + k.at] ^= 0x20;
    std::ofstream(dir / "journal.bin", std::ios::binary | std::ios::trunc) << journal;
    const JournalScan scan = ScanJournal(dir, false);
    EXPECT_EQ(scan.entries.size(), 15u) << k.name;
    EXPECT_FALSE(scan.torn_tail) << k.name;
    ASSERT_EQ(scan.damaged.size(), 1u) << k.name;
    EXPECT_EQ(scan.damaged[0].offset, offsets[8]) << k.name;
    EXPECT_EQ(scan.damaged[0].bytes, offsets[9] - offsets[8]) << k.name;
    EXPECT_EQ(scan.damaged[0].records, k.name == "payload" ? 1 : 0) << k.name;
    const auto [code, out] = RunCommand("run " + file.string() +
                                        " --resume --threads 2 --no-report --out " + dir.string());
    EXPECT_EQ(code, 0) << out;
    EXPECT_NE(out.find(k.says), std::string::npos) << out;
    EXPECT_EQ(out.find("torn"), std::string::npos) << out;
    EXPECT_NE(out.find("(1 this session"), std::string::npos) << out;
    for (const char* f : {"runs.csv", "frozen.bin", "frozen.idx"}) {
      EXPECT_EQ(Slurp(dir / f), Slurp(reference / f)) << k.name << " " << f;
    }
    // The journal was rewritten without the bad record: a clean scan of 16.
    const JournalScan after = ScanJournal(dir, false);
    EXPECT_EQ(after.entries.size(), 16u);
    EXPECT_TRUE(after.damaged.empty());
    EXPECT_FALSE(after.torn_tail);
  }
}

TEST(Engine, TornFinalRecordIsDetectedAndRedone) {
  const Campaign c = LoadCampaign(kSource / "campaigns/smoke.toml");
  const fs::path reference = Fresh("torn_ref"), dir = Fresh("torn");
  RunInto(c, reference, 1);
  RunInto(c, dir, 1);
  // Cut the journal in the middle of its last record, as a kill during write() would.
  const std::uintmax_t size = fs::file_size(dir / "journal.bin");
  fs::resize_file(dir / "journal.bin", size - 1000);
  const JournalScan before = ScanJournal(dir, false);
  EXPECT_TRUE(before.torn_tail);
  EXPECT_EQ(before.entries.size(), 15u);
  const CampaignOutcome r = RunInto(c, dir, 2, /*resume=*/true);
  EXPECT_TRUE(r.torn_tail_repaired);
  EXPECT_EQ(r.run_this_session, 1);
  EXPECT_EQ(Slurp(dir / "runs.csv"), Slurp(reference / "runs.csv"));
  EXPECT_EQ(Slurp(dir / "frozen.bin"), Slurp(reference / "frozen.bin"));
}

TEST(Engine, CorruptedRecordIsCaughtByItsChecksum) {
  const Campaign c = LoadCampaign(kSource / "campaigns/smoke.toml");
  const fs::path dir = Fresh("crc");
  RunInto(c, dir, 1);
  std::string journal = Slurp(dir / "journal.bin");
  journal[journal.size() - 10] ^= 0x40;  // one flipped bit in the last record's payload
  std::ofstream(dir / "journal.bin", std::ios::binary) << journal;
  const JournalScan scan = ScanJournal(dir, false);
  EXPECT_TRUE(scan.torn_tail);
  EXPECT_EQ(scan.entries.size(), 15u);
}

TEST(Engine, ResumingAChangedCampaignIsRefused) {
  const fs::path file = Root() / "changing.toml";
  std::string text = Slurp(kSource / "campaigns/smoke.toml");
  const std::string from = "aircraft = \"campaigns/";
  text.replace(text.find(from), from.size(),
               "aircraft = \"" + (kSource / "campaigns").string() + "/");
  std::ofstream(file) << text;
  const fs::path dir = Fresh("changed");
  EngineOptions o;
  o.out = dir;
  o.stop_after = 3;
  const CampaignOutcome partial = RunCampaign(LoadCampaign(file), o);
  EXPECT_FALSE(partial.complete);
  std::ofstream(file, std::ios::app) << "# edited\n";
  try {
    RunInto(LoadCampaign(file), dir, 1, true);
    FAIL() << "resume of a changed campaign was accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("campaign file changed"), std::string::npos) << e.what();
  }
}

TEST(Engine, ResumingResultsOfAnotherVersionIsRefused) {
  const Campaign c = LoadCampaign(kSource / "campaigns/smoke.toml");
  const fs::path dir = Fresh("other_version");
  EngineOptions o;
  o.out = dir;
  o.stop_after = 2;
  RunCampaign(c, o);
  nlohmann::ordered_json m = nlohmann::ordered_json::parse(Slurp(dir / "manifest.json"));
  ASSERT_TRUE(m.contains("git_commit"));
  m["git_commit"] = "0123456789ab";
  std::ofstream(dir / "manifest.json") << m.dump(2);
  try {
    RunInto(c, dir, 1, true);
    FAIL() << "resume across versions was accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("0123456789ab"), std::string::npos) << e.what();
  }
}

TEST(Engine, ExistingResultsWithoutResumeAreRefused) {
  const Campaign c = LoadCampaign(kSource / "campaigns/smoke.toml");
  const fs::path dir = Fresh("twice");
  RunInto(c, dir, 1);
  EXPECT_THROW(RunInto(c, dir, 1), std::runtime_error);
}

TEST(Engine, UnwritableOutputIsAnErrorNotACrash) {
  const Campaign c = LoadCampaign(kSource / "campaigns/smoke.toml");
  try {
    RunInto(c, "/proc/icestab_cannot_write_here", 1);
    FAIL() << "no error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("/proc/icestab_cannot_write_here"), std::string::npos);
  }
}

TEST(Engine, FailedRunsAreRowsAndRunsInEqualRunsOut) {
  // κ far beyond 3 (extrapolated) makes the aircraft leave its envelope: failures, recorded.
  const fs::path file = Root() / "failing.toml";
  std::ofstream(file) << "aircraft = \"" << (kSource / "campaigns/aircraft/twin_otter.toml").string()
                      << "\"\n[icing]\nkappa = [1.0, 12.0, 25.0]\nallow_extrapolation = true\n"
                         "t1 = 0.0\nduration = 5.0\n"
                         "[controller]\ntype = \"ars_lqr\"\n[initial_conditions]\ncount = 3\n"
                         "h = { distribution = \"uniform\", min = -5.0, max = 5.0 }\n";
  const Campaign c = LoadCampaign(file);
  const fs::path dir = Fresh("failing");
  const CampaignOutcome r = RunInto(c, dir, 2);
  EXPECT_TRUE(r.complete);
  EXPECT_EQ(r.done, 9);
  const ResultsReader reader(dir);
  ASSERT_EQ(reader.runs().size(), 9u);
  std::int64_t not_ok = 0;
  for (const RunRow& row : reader.runs()) not_ok += row.status != "ok";
  EXPECT_GE(not_ok, 3);
  EXPECT_LT(not_ok, 9);
  for (const auto& [status, n] : r.status_counts) EXPECT_GT(n, 0) << status;
}

TEST(Engine, PartialStoreIsReadableAndMarkedPartial) {
  const Campaign c = LoadCampaign(kSource / "campaigns/smoke.toml");
  const fs::path dir = Fresh("partial");
  EngineOptions o;
  o.out = dir;
  o.threads = 1;
  o.stop_after = 5;
  const CampaignOutcome r = RunCampaign(c, o);
  EXPECT_FALSE(r.complete);
  EXPECT_TRUE(r.interrupted);
  const ResultsReader reader(dir);
  EXPECT_FALSE(reader.complete());
  EXPECT_EQ(reader.total_runs(), 16);
  EXPECT_EQ(reader.runs().size(), 5u);
  EXPECT_EQ(reader.campaign_hash(), c.hash);
  const std::vector<FrozenEntry> f = reader.Frozen(reader.runs()[0].run_id);
  ASSERT_EQ(f.size(), 100u);  // 30 s at N = 3
  EXPECT_EQ(f[0].eig_closed.size(), 7u);
  EXPECT_LT(f[0].closed_abscissa, -f[0].lambda);
}

// A small store with the time-varying analysis: tests/report/data/ltv_small.toml (12 runs of
// 20 s, 5 s windows every 1 s), run once per test process.
const fs::path& LtvStore() {
  static const fs::path dir = [] {
    const fs::path d = Fresh("ltv_small");
    RunInto(LoadCampaign(kSource / "tests/report/data/ltv_small.toml"), d, 2);
    return d;
  }();
  return dir;
}

// A copy of LtvStore() to damage.
fs::path CopyOfLtvStore(const std::string& name) {
  const fs::path d = Fresh(name);
  fs::copy(LtvStore(), d, fs::copy_options::recursive);
  return d;
}

// The error ResultsReader(dir) (and, when it opens, LtvWindows of every run) throws; "" if none.
std::string ReadError(const fs::path& dir) {
  try {
    const ResultsReader store(dir);
    for (const RunRow& r : store.runs()) store.LtvWindows(r.run_id);
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return "";
}

TEST(WindowSeries, EveryAnalysedRunHasItsSeriesAndItsWorstWindowIsTheRowsOne) {
  const ResultsReader store(LtvStore());
  ASSERT_TRUE(store.has_ltv_windows());
  ASSERT_EQ(store.runs().size(), 12u);
  for (const RunRow& r : store.runs()) {
    ASSERT_FALSE(r.ltv_certified.empty()) << r.run_id;
    const std::optional<std::vector<LtvWindow>> w = store.LtvWindows(r.run_id);
    ASSERT_TRUE(w.has_value()) << r.run_id;
    ASSERT_EQ(w->size(), 16u) << r.run_id;  // 20 s, 5 s windows every 1 s: starts 0 … 15 s
    const LtvWindow* worst = &w->front();
    for (std::size_t j = 0; j < w->size(); ++j) {
      EXPECT_EQ((*w)[j].t_s, static_cast<double>(10 * j) * 0.1) << r.run_id << " " << j;
      if ((*w)[j].log_growth > worst->log_growth) worst = &(*w)[j];
    }
    EXPECT_EQ(std::exp(worst->log_growth), r.ltv_max_window_growth) << r.run_id;
    EXPECT_EQ(worst->t_s, r.ltv_max_window_t_s) << r.run_id;
  }
  // The replayed run's series is the stored one, bit for bit.
  const Campaign c = LoadCampaign(kSource / "tests/report/data/ltv_small.toml");
  const RunOutput out = ExecuteRun(c, DescribeRun(c, 5));
  const auto idx = CsvTable::Read(LtvStore() / "ltv_windows.idx");
  std::string stored = Slurp(LtvStore() / "ltv_windows.bin");
  const std::size_t off = static_cast<std::size_t>(CsvInteger(idx, 5, idx.Column("offset")));
  EXPECT_EQ(out.ltv_windows_blob, stored.substr(off, out.ltv_windows_blob.size()));
}

TEST(WindowSeries, DamagedFilesAreErrorsNamingTheFileNeverZeros) {
  {  // ltv_windows.bin truncated by 16 bytes (one window)
    const fs::path d = CopyOfLtvStore("damaged_truncated");
    fs::resize_file(d / "ltv_windows.bin", fs::file_size(d / "ltv_windows.bin") - 16);
    const std::string e = ReadError(d);
    EXPECT_NE(e.find((d / "ltv_windows.bin").string()), std::string::npos) << e;
    EXPECT_NE(e.find("truncated"), std::string::npos) << e;
  }
  {  // one series' length in the index not 8 + 16·k
    const fs::path d = CopyOfLtvStore("damaged_idx");
    std::string idx = Slurp(d / "ltv_windows.idx");
    const std::size_t row = idx.find('\n') + 1, end = idx.find('\n', row);
    idx.replace(row, end - row, "0,0,263");
    std::ofstream(d / "ltv_windows.idx", std::ios::binary) << idx;
    const std::string e = ReadError(d);
    EXPECT_NE(e.find((d / "ltv_windows.idx").string()), std::string::npos) << e;
  }
  {  // a series' count changed inside ltv_windows.bin (the sizes still add up)
    const fs::path d = CopyOfLtvStore("damaged_count");
    std::string bin = Slurp(d / "ltv_windows.bin");
    bin[4] = static_cast<char>(bin[4] + 1);
    std::ofstream(d / "ltv_windows.bin", std::ios::binary) << bin;
    const std::string e = ReadError(d);
    EXPECT_NE(e.find((d / "ltv_windows.bin").string()), std::string::npos) << e;
    EXPECT_NE(e.find("run 0's series"), std::string::npos) << e;
  }
  {  // the series files deleted while the manifest names their format
    const fs::path d = CopyOfLtvStore("damaged_missing");
    fs::remove(d / "ltv_windows.bin");
    const std::string e = ReadError(d);
    EXPECT_NE(e.find((d / "ltv_windows.bin").string() + " is missing"), std::string::npos) << e;
  }
  {  // a series for a run that has no analysis: runs.csv's run 3 without its ltv_ columns
    const fs::path d = CopyOfLtvStore("damaged_extra");
    const ResultsReader store(d);
    std::string runs = RunsCsvHeader();
    for (RunRow r : store.runs()) {
      if (r.run_id == 3) r.ltv_certified.clear();
      runs += FormatRunRow(r);
    }
    std::ofstream(d / "runs.csv", std::ios::binary) << runs;
    const std::string e = ReadError(d);
    EXPECT_NE(e.find("has a series for run 3"), std::string::npos) << e;
  }
}

TEST(WindowSeries, AStoreWrittenBeforeTheSeriesReadsWithoutThem) {
  // The store as icestab wrote it before the series were kept: no "ltv_windows" in the
  // manifest, no ltv_windows.* (runs.csv keeps each run's worst window).
  const fs::path d = CopyOfLtvStore("before_series");
  fs::remove(d / "ltv_windows.bin");
  fs::remove(d / "ltv_windows.idx");
  nlohmann::ordered_json m = nlohmann::ordered_json::parse(Slurp(d / "manifest.json"));
  ASSERT_EQ(m.at("ltv_windows"), "icestab-ltv-windows-1");
  m.erase("ltv_windows");
  std::ofstream(d / "manifest.json") << m.dump(2) << "\n";
  const ResultsReader store(d);
  EXPECT_FALSE(store.has_ltv_windows());
  ASSERT_EQ(store.runs().size(), 12u);
  for (const RunRow& r : store.runs()) EXPECT_FALSE(store.LtvWindows(r.run_id).has_value());
}

TEST(Journal, RecordsWithAndWithoutWindowSeriesScanTogether) {
  // A record without a series is the first format ("ISJR", 28-byte header), one with a series
  // "ISJ2" (32 bytes); a journal may hold both (a merge of old and new records), and each is
  // checked by its CRC.
  RunRow row;
  row.run_id = 7;
  row.status = "ok";
  const std::string frozen = "FROZEN", windows = "ISLW\0\0\0\0";
  const std::string plain = EncodeJournalRecord(row, 0.5, frozen);
  const std::string with = EncodeJournalRecord(row, 0.5, frozen, std::string_view(windows.data(), 8));
  EXPECT_EQ(plain.substr(0, 4), "ISJR");
  EXPECT_EQ(with.substr(0, 4), "ISJ2");
  EXPECT_EQ(with.size(), plain.size() + 4 + 8);
  std::int64_t id = -1;
  std::size_t n = 0;
  ASSERT_TRUE(CheckJournalRecord(with, &id, &n));
  EXPECT_EQ(id, 7);
  EXPECT_EQ(n, with.size());
  std::string flipped = with;
  flipped.back() ^= 1;  // in the series
  EXPECT_FALSE(CheckJournalRecord(flipped, &id, &n));
  const fs::path d = Fresh("mixed_journal");
  fs::create_directories(d);
  std::ofstream(d / "journal.bin", std::ios::binary) << plain << with << plain.substr(0, 20);
  const JournalScan scan = ScanJournal(d, false);
  ASSERT_EQ(scan.entries.size(), 2u);
  EXPECT_TRUE(scan.torn_tail);
  EXPECT_EQ(scan.entries[0].windows_len, 0u);
  EXPECT_EQ(scan.entries[0].header_len, 28u);
  EXPECT_EQ(scan.entries[1].windows_len, 8u);
  EXPECT_EQ(scan.entries[1].header_len, 32u);
  EXPECT_EQ(scan.entries[1].offset, plain.size() + 32);
  EXPECT_EQ(scan.valid_bytes, plain.size() + with.size());
}

TEST(RunsCsv, HeaderIsTheDocumentedOne) {
  // docs/results-format.md; existing stores are read by these names.
  EXPECT_EQ(RunsCsvHeader(),
            "run_id,ic_index,variant,kappa,steps,dh_m,du_mps,dalpha_or_dw,dq_rad_s,dtheta_rad,"
            "status,message,cost_J,cost_lqr,lambda_min,lambda_max,max_cl_abscissa,"
            "min_certificate_margin,max_abs_h_err_m,max_abs_u_err_mps,settling_time_s,"
            "saturated_steps,n_redesigns,controller,iae_h,iae_u,effort_e,effort_t,"
            "q_sign_changes,tv_delta_e,tv_delta_t,max_alpha_dev_deg,max_weight_norm,"
            "max_coupled_abscissa,max_true_cl_abscissa,min_true_certificate_margin,"
            "min_pm_deg,min_delay_margin_s,min_disk_alpha,min_disk_gm_db,min_disk_pm_deg,"
            "max_gm_low_db,"
            "ltv_growth_exponent,ltv_mean_trace,ltv_max_window_growth,ltv_max_window_t_s,"
            "ltv_certified,ltv_rate_bound,ltv_bound_constant,"
            "mpc_qp_solves,mpc_qp_failures,mpc_max_iterations,mpc_mean_iterations,"
            "mpc_redesign_failures,mpc_max_dare_residual,"
            "optimal_cost_J,optimal_kkt_residual,optimal_status,"
            "true_CX0_factor,true_CX_alpha_factor,true_CX_alpha2_factor,true_CZ0_factor,"
            "true_CZ_alpha_factor,true_CZ_q_factor,true_CZ_de_factor,true_Cm0_factor,"
            "true_Cm_alpha_factor,true_Cm_q_factor,true_Cm_de_factor,true_mass_factor,"
            "true_iyy_factor,true_dC_CX0_factor,true_dC_CX_alpha_factor,"
            "true_dC_CX_alpha2_factor,true_dC_CZ0_factor,true_dC_CZ_alpha_factor,"
            "true_dC_CZ_q_factor,true_dC_CZ_de_factor,true_dC_Cm0_factor,"
            "true_dC_Cm_alpha_factor,true_dC_Cm_q_factor,true_dC_Cm_de_factor,"
            "true_ice_onset_shift_s,true_ice_duration_factor\n");
}

// A row with a distinct value in every column, and free text that needs quoting.
RunRow DistinctRow() {
  RunRow r;
  r.run_id = 12345678901;
  r.ic_index = 7;
  r.variant = "climb, \"iced\"";
  r.kappa = 2.5;
  r.steps = 20;
  r.delta = {1.5, -0.25, 0.001, -2e-5, 3e-300};
  r.status = "diverged";
  r.message = "at t = 41.3 s: airspeed 19.9 m/s\nleft [20, 150] m/s";
  r.cost_J = 1.0 / 3.0;
  r.cost_lqr = std::numeric_limits<double>::quiet_NaN();
  r.lambda_min = 0.1;
  r.lambda_max = std::numeric_limits<double>::infinity();
  r.max_cl_abscissa = -0.75;
  r.min_certificate_margin = 0.05;
  r.max_abs_h_err_m = 4.25;
  r.max_abs_u_err_mps = 0.125;
  r.settling_time_s = 88.0;
  r.saturated_steps = 3;
  r.n_redesigns = 333;
  r.controller = "ars_lqr";
  r.metrics = {1.25, 2.5, 3.75, 5.0, 11, 6.25, 7.5, 8.75};
  r.max_weight_norm = -std::numeric_limits<double>::infinity();
  r.max_coupled_abscissa = -1e-12;
  r.max_true_cl_abscissa = 0.0625;
  r.min_true_certificate_margin = -0.03125;
  r.min_pm_deg = 61.5;
  r.min_delay_margin_s = 0.041;
  r.min_disk_alpha = 1.25;
  r.min_disk_gm_db = 12.5;
  r.min_disk_pm_deg = std::numeric_limits<double>::quiet_NaN();
  r.max_gm_low_db = -std::numeric_limits<double>::infinity();
  r.mpc_qp_solves = 1000;
  r.mpc_qp_failures = 3;
  r.mpc_max_iterations = 9;
  r.mpc_mean_iterations = 5.75;
  r.mpc_redesign_failures = 1;
  r.mpc_max_dare_residual = 2.5e-16;
  r.optimal_cost_J = 12693.99;
  r.optimal_kkt_residual = 8.4e-7;
  r.optimal_status = "solved";
  for (int i = 0; i < kNumAero; ++i) {
    r.dispersion.aero_factor.value[i] = 1.0 + 0.01 * (i + 1);
    r.dispersion.ice_delta_factor.value[i] = 1.0 - 0.02 * (i + 1);
  }
  r.dispersion.mass_factor = 1.03;
  r.dispersion.iyy_factor = 0.97;
  r.dispersion.ice_onset_shift_s = -0.4;
  r.dispersion.ice_duration_factor = 1.2;
  return r;
}

TEST(RunsCsv, QuotesCommasAndLineBreaksInTextRoundTrip) {
  const RunRow r = DistinctRow();
  const std::string text = FormatRunRow(r);
  EXPECT_NE(text.find("\"climb, \"\"iced\"\"\""), std::string::npos) << text;
  const RunRow back = ParseRunRow(text, "row");
  EXPECT_EQ(back.variant, r.variant);
  EXPECT_EQ(back.message, r.message);
  EXPECT_EQ(FormatRunRow(back), text);
}

TEST(RunsCsv, ColumnsAreReadByNameInAnyOrderWithExtraColumnsIgnored) {
  const std::string original = FormatRunRow(DistinctRow());
  const CsvTable parsed(RunsCsvHeader() + original, "original");
  // The same cells with the columns reversed and a column this version does not know.
  std::string text = "a_later_column";
  for (std::size_t j = parsed.header().size(); j-- > 0;) text += "," + parsed.header()[j];
  text += "\n\"x, y\"";
  for (std::size_t j = parsed.header().size(); j-- > 0;) {
    text += "," + CsvCell(parsed.records()[0][j]);
  }
  text += "\n";
  const std::vector<RunRow> rows = ReadRunRows(CsvTable(text, "reordered"));
  ASSERT_EQ(rows.size(), 1u);
  EXPECT_EQ(FormatRunRow(rows[0]), original);
}

TEST(RunsCsv, MissingColumnIsAnErrorNamingIt) {
  std::string header = RunsCsvHeader();
  header.replace(header.find("cost_J,"), 7, "");
  std::string row = FormatRunRow(DistinctRow());
  const CsvTable full(RunsCsvHeader() + row, "full");
  std::string text = header;
  for (std::size_t j = 0; j < full.header().size(); ++j) {
    if (full.header()[j] == "cost_J") continue;
    text += (text.size() == header.size() ? "" : ",") + CsvCell(full.records()[0][j]);
  }
  text += "\n";
  try {
    ReadRunRows(CsvTable(text, "old/runs.csv"));
    FAIL() << "no error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("old/runs.csv: no column 'cost_J'"), std::string::npos)
        << e.what();
  }
}

TEST(RunsCsv, AStoreWrittenBeforeThePlantAndMarginColumnsStillReads) {
  // runs.csv as written before issues 13 and 14: no true_*, no margin columns (nor the later
  // ltv_, mpc_ and optimal_ ones).
  const CsvTable full(RunsCsvHeader() + FormatRunRow(DistinctRow()), "full");
  std::string header, row;
  for (std::size_t j = 0; j < full.header().size(); ++j) {
    const std::string& name = full.header()[j];
    if (name.rfind("true_", 0) == 0 || name.find("_true_") != std::string::npos ||
        name.rfind("min_pm", 0) == 0 || name.rfind("min_delay", 0) == 0 ||
        name.rfind("min_disk", 0) == 0 || name == "max_gm_low_db" || name.rfind("ltv_", 0) == 0 ||
        name.rfind("mpc_", 0) == 0 || name.rfind("optimal_", 0) == 0) {
      continue;
    }
    header += (header.empty() ? "" : ",") + name;
    row += (row.empty() ? "" : ",") + CsvCell(full.records()[0][j]);
  }
  EXPECT_EQ(header.rfind("max_coupled_abscissa"), header.size() - 20);  // the old last column
  const std::vector<RunRow> rows = ReadRunRows(CsvTable(header + "\n" + row + "\n", "old"));
  ASSERT_EQ(rows.size(), 1u);
  const RunRow& r = rows[0];
  const RunRow d = DistinctRow();
  EXPECT_EQ(r.cost_J, d.cost_J);
  // Its plant was the design model: the true values are the believed ones.
  EXPECT_EQ(r.max_true_cl_abscissa, d.max_cl_abscissa);
  EXPECT_EQ(r.min_true_certificate_margin, d.min_certificate_margin);
  EXPECT_TRUE(r.dispersion.identity());
  EXPECT_TRUE(std::isnan(r.min_pm_deg));
  EXPECT_TRUE(std::isnan(r.max_gm_low_db));
  EXPECT_TRUE(std::isnan(r.ltv_growth_exponent));
  EXPECT_TRUE(r.ltv_certified.empty());
  EXPECT_TRUE(std::isnan(r.mpc_qp_failures));
  EXPECT_TRUE(std::isnan(r.mpc_mean_iterations));
  EXPECT_TRUE(std::isnan(r.optimal_cost_J));
  EXPECT_TRUE(std::isnan(r.optimal_kkt_residual));
  EXPECT_TRUE(r.optimal_status.empty());
}

TEST(Manifest, CarriesWhatTheFigureScriptNeeds) {
  // The figure script labels the third initial-condition axis from the manifest (it reads no
  // TOML): "w_mps" when the campaign perturbs w, else "alpha_rad".
  const fs::path file = Root() / "perturbs_w.toml";
  std::ofstream(file) << "aircraft = \"" << (kSource / "campaigns/aircraft/twin_otter.toml").string()
                      << "\"\n[icing]\nkappa = [1.0]\n[controller]\ntype = \"ars_lqr\"\n"
                         "[initial_conditions]\ncount = 4\n"
                         "w = { distribution = \"uniform\", min = -1.0, max = 1.0 }\n";
  for (const auto& [campaign, third] :
       {std::pair{LoadCampaign(file), "w_mps"},
        std::pair{LoadCampaign(kSource / "campaigns/smoke.toml"), "alpha_rad"}}) {
    const fs::path dir = Fresh("manifest");
    StoreCounts counts;
    counts.total = campaign.run_count;
    WriteManifest(dir, campaign, counts, "2000-01-01T00:00:00Z", "");
    const nlohmann::json m = nlohmann::json::parse(Slurp(dir / "manifest.json"));
    EXPECT_EQ(m.at("initial_conditions").at("third_dimension"), third);
    EXPECT_EQ(m.at("initial_conditions").at("count"), campaign.initial_conditions.count);
    ASSERT_EQ(m.at("variants").size(), campaign.variants.size());
    EXPECT_EQ(m.at("variants")[0].at("name"), campaign.variants[0].scenario.name);
    EXPECT_EQ(m.at("campaign_text"), campaign.text);
    const ManifestSummary back = ReadManifest(dir);
    EXPECT_EQ(back.campaign_hash, campaign.hash);
    EXPECT_EQ(back.runs_total, campaign.run_count);
    EXPECT_EQ(back.started_utc, "2000-01-01T00:00:00Z");
    EXPECT_FALSE(back.complete);
  }
}

TEST(Engine, ManifestWithImpossibleCountsOrHashIsRefused) {
  // Issue 18: a manifest's runs_total of −5 printed "16 of -5", and a bad hash "stoull".
  const Campaign campaign = LoadCampaign(kSource / "campaigns/smoke.toml");
  const fs::path dir = Fresh("bad_manifest");
  StoreCounts counts;
  counts.total = campaign.run_count;
  WriteManifest(dir, campaign, counts, "2000-01-01T00:00:00Z", "");
  const nlohmann::json good = nlohmann::json::parse(Slurp(dir / "manifest.json"));
  ASSERT_NO_THROW(ReadManifest(dir));
  const std::vector<std::pair<std::string, nlohmann::json>> cases = {
      {"runs_total", -5},          {"runs_done", -1},
      {"runs_done", 1'000'000},    {"campaign_fnv1a64", "xyz"},
      {"campaign_fnv1a64", ""},    {"campaign_fnv1a64", "0123456789abcdef0"},
      {"complete", true}};
  for (const auto& [key, value] : cases) {
    nlohmann::json bad = good;
    bad[key] = value;
    std::ofstream(dir / "manifest.json", std::ios::trunc) << bad.dump();
    try {
      ReadManifest(dir);
      ADD_FAILURE() << key << " = " << value.dump() << " was accepted";
    } catch (const std::runtime_error& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find("manifest.json"), std::string::npos) << what;
      EXPECT_EQ(what.find("stoull"), std::string::npos) << what;
      EXPECT_NE(what.find(key == "complete" ? "complete" : key == "campaign_fnv1a64"
                                                                ? "campaign_fnv1a64"
                                                                : "runs_"),
                std::string::npos)
          << what;
    }
  }
}

}  // namespace
}  // namespace icestab
