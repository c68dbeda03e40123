// SPDX-License-Identifier: GPL-3.0-or-later
// `mpirun -n P icestab run` (issue 17): the store of P ranks × T threads is the one-thread
// store byte for byte (manifest less times); a rank killed mid-run, or the job interrupted,
// then --resume, gives the same bytes; a bad campaign file is reported once. Built only with
// MPI (ICESTAB_MPI).
#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "icestab/campaign/journal.hpp"
#include "support/temp_dir.hpp"

namespace {

namespace fs = std::filesystem;
const fs::path kSource(ICESTAB_SOURCE_DIR);

// CI runs as root, where OpenMPI's mpirun wants these.
const bool kRootAllowed = [] {
  ::setenv("OMPI_ALLOW_RUN_AS_ROOT", "1", 1);
  ::setenv("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1", 1);
  return true;
}();

struct Result {
  int exit_code;
  std::string out;  // stdout and stderr together
};

Result Shell(const std::string& cmd) {
  FILE* pipe = popen((cmd + " 2>&1").c_str(), "r");
  std::string out;
  char buf[4096];
  while (std::size_t n = std::fread(buf, 1, sizeof buf, pipe)) out.append(buf, n);
  const int status = pclose(pipe);
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, out};
}

std::string Icestab() { return std::string(ICESTAB_EXE); }
// mpirun -n P (oversubscribed: the machines running the tests have fewer cores than ranks).
std::string Mpirun(int ranks) {
  return std::string(ICESTAB_MPIEXEC) + " -n " + std::to_string(ranks) + " --oversubscribe " +
         Icestab();
}

std::string Slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

std::string ManifestLessTimes(const fs::path& dir) {
  static const std::regex times("\"(started_utc|finished_utc)\": \"[^\"]*\"");
  return std::regex_replace(Slurp(dir / "manifest.json"), times, "\"$1\": \"\"");
}

fs::path Fresh(const std::string& name) {
  const fs::path p = icestab::testing::TempDir() / name;
  fs::remove_all(p);
  return p;
}

// The canonical files (the window series absent from both for a campaign without
// analysis.ltv), the manifest less times and the time series.
void ExpectSameStore(const fs::path& a, const fs::path& b) {
  for (const char* f : {"runs.csv", "frozen.bin", "frozen.idx", "ltv_windows.bin",
                        "ltv_windows.idx"}) {
    EXPECT_EQ(fs::exists(a / f), fs::exists(b / f)) << f << " of " << a << " and " << b;
    EXPECT_EQ(Slurp(a / f), Slurp(b / f)) << f << " of " << a << " and " << b;
  }
  EXPECT_FALSE(Slurp(a / "runs.csv").empty());
  EXPECT_EQ(ManifestLessTimes(a), ManifestLessTimes(b));
  for (const auto& e : fs::directory_iterator(b / "timeseries")) {
    EXPECT_EQ(Slurp(a / "timeseries" / e.path().filename()), Slurp(e.path())) << e.path();
  }
}

// Runs `campaign` with --threads 1 in one process and under mpirun as given, and compares.
void ExpectMpiEqualsOneThread(const std::string& campaign, const std::string& name,
                              const std::vector<std::pair<int, int>>& ranks_threads) {
  const fs::path single = Fresh(name + "_single");
  const Result r1 = Shell(Icestab() + " run " + campaign + " --threads 1 --no-report --out " +
                          single.string());
  ASSERT_EQ(r1.exit_code, 0) << r1.out;
  for (const auto& [ranks, threads] : ranks_threads) {
    const fs::path dir = Fresh(name + "_mpi" + std::to_string(ranks) + "x" + std::to_string(threads));
    const Result r = Shell(Mpirun(ranks) + " run " + campaign + " --threads " +
                           std::to_string(threads) + " --no-report --out " + dir.string());
    ASSERT_EQ(r.exit_code, 0) << r.out;
    EXPECT_NE(r.out.find("MPI: " + std::to_string(ranks) + " ranks; rank 0 journaled"),
              std::string::npos)
        << r.out;
    ExpectSameStore(dir, single);
  }
}

TEST(Mpi, SmokeOnThreeRanksAndTwoByTwoGivesTheBytesOfOneThread) {
  ExpectMpiEqualsOneThread((kSource / "campaigns/smoke.toml").string(), "smoke",
                           {{3, 1}, {2, 2}});
}

TEST(Mpi, Fig13OnThreeRanksGivesTheBytesOfOneThread) {
  // fig13 has analysis.ltv: the window series travel from the ranks in their journal records.
  ExpectMpiEqualsOneThread((kSource / "campaigns/paper/fig13_eigenvalues.toml").string(), "fig13",
                           {{3, 1}});
  EXPECT_EQ(Slurp(icestab::testing::TempDir() / "fig13_single" / "ltv_windows.bin").size(),
            100u * (8 + 16 * 91));  // 100 runs, 91 windows each (10 s every 1 s over 100 s)
}

// 160 full 100 s runs (~10 ms each): long enough to kill a rank mid-way.
fs::path KillableCampaign() {
  const fs::path p = icestab::testing::TempDir() / "killable.toml";
  std::ofstream(p) << "name = \"killable\"\n"
                      "aircraft = \"" << (kSource / "campaigns/aircraft/twin_otter.toml").string()
                   << "\"\nseed = 5\n[reference]\nh_ref = 1800.0\n"
                      "[icing]\nkappa = [1.0, 3.0]\n"
                      "[controller]\ntype = \"ars_lqr\"\nsteps = [3, 20]\n"
                      "[initial_conditions]\ncount = 40\n"
                      "h = { distribution = \"uniform\", min = -5.0, max = 5.0 }\n"
                      "alpha_deg = { distribution = \"normal\", sigma = 0.2 }\n"
                      "[record]\nfrozen = \"all\"\ntimeseries = \"first\"\ntimeseries_count = 3\n";
  return p;
}

// The pid of the icestab process of MPI rank `rank` writing into `dir` (from /proc: its
// command line names dir, its environment the rank); -1 when there is none.
pid_t FindRank(const fs::path& dir, int rank) {
  const std::string want_rank = "OMPI_COMM_WORLD_RANK=" + std::to_string(rank);
  for (const auto& e : fs::directory_iterator("/proc")) {
    const std::string name = e.path().filename();
    if (name.find_first_not_of("0123456789") != std::string::npos) continue;
    std::string cmdline = Slurp(e.path() / "cmdline");
    for (char& ch : cmdline) ch = ch == '\0' ? ' ' : ch;
    if (cmdline.rfind(Icestab() + " ", 0) != 0 || cmdline.find(dir.string()) == std::string::npos) {
      continue;
    }
    const std::string env = Slurp(e.path() / "environ");
    std::size_t p = 0;
    while (p < env.size()) {
      const std::size_t end = env.find('\0', p);
      if (env.compare(p, (end == std::string::npos ? env.size() : end) - p, want_rank) == 0) {
        return static_cast<pid_t>(std::stol(name));
      }
      if (end == std::string::npos) break;
      p = end + 1;
    }
  }
  return -1;
}

TEST(Mpi, ARankKilledMidRunThenResumeGivesTheSameBytes) {
  const fs::path file = KillableCampaign();
  const fs::path single = Fresh("killable_single");
  const Result r1 = Shell(Icestab() + " run " + file.string() + " --threads 2 --no-report --out " +
                          single.string());
  ASSERT_EQ(r1.exit_code, 0) << r1.out;
  constexpr std::size_t kTotal = 160;
  for (int victim : {1, 0}) {
    const fs::path dir = Fresh("killed_rank" + std::to_string(victim));
    const std::string cmd = Mpirun(3) + " run " + file.string() + " --threads 1 --no-report --out " +
                            dir.string() + " > " + (dir.string() + ".log") + " 2>&1";
    const pid_t job = fork();
    ASSERT_GE(job, 0);
    if (job == 0) {
      ::execl("/bin/sh", "sh", "-c", cmd.c_str(), static_cast<char*>(nullptr));
      _exit(127);
    }
    // Wait for 20 journaled runs, then kill the rank.
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
    std::size_t journaled = 0;
    while (std::chrono::steady_clock::now() < deadline) {
      journaled = icestab::ScanJournal(dir, false).entries.size();
      if (journaled >= 20) break;
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    ASSERT_GE(journaled, 20u) << Slurp(dir.string() + ".log");
    const pid_t pid = FindRank(dir, victim);
    ASSERT_GT(pid, 0) << "no rank " << victim;
    ::kill(pid, SIGKILL);
    int status = 0;
    ::waitpid(job, &status, 0);
    EXPECT_FALSE(WIFEXITED(status) && WEXITSTATUS(status) == 0)
        << "the job went on without rank " << victim << "\n" << Slurp(dir.string() + ".log");
    const std::size_t kept = icestab::ScanJournal(dir, false).entries.size();
    EXPECT_LT(kept, kTotal) << "the campaign ended before the kill";
    const Result r = Shell(Mpirun(3) + " run " + file.string() +
                           " --threads 1 --resume --no-report --out " + dir.string());
    ASSERT_EQ(r.exit_code, 0) << r.out;
    ExpectSameStore(dir, single);
  }
}

TEST(Mpi, CancelledJobStopsCleanlyAndResumesToTheSameBytes) {
  // SIGTERM to every rank (a scheduler's cancel): runs in flight finish, rank 0 writes a partial
  // store with no torn record, every rank exits with 3, and --resume (here one process)
  // completes it.
  const fs::path file = KillableCampaign();
  const fs::path single = Fresh("sigint_single");
  const Result r1 = Shell(Icestab() + " run " + file.string() + " --threads 2 --no-report --out " +
                          single.string());
  ASSERT_EQ(r1.exit_code, 0) << r1.out;
  const fs::path dir = Fresh("sigint_mpi");
  const pid_t job = fork();
  ASSERT_GE(job, 0);
  if (job == 0) {
    const int log = ::open((dir.string() + ".log").c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    ::dup2(log, 1);
    ::dup2(log, 2);
    ::execl(ICESTAB_MPIEXEC, ICESTAB_MPIEXEC, "-n", "3", "--oversubscribe", ICESTAB_EXE, "run",
            file.c_str(), "--threads", "1", "--no-report", "--out", dir.c_str(),
            static_cast<char*>(nullptr));
    _exit(127);
  }
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  std::size_t journaled = 0;
  while (std::chrono::steady_clock::now() < deadline) {
    journaled = icestab::ScanJournal(dir, false).entries.size();
    if (journaled >= 20) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  ASSERT_GE(journaled, 20u) << Slurp(dir.string() + ".log");
  // As a batch scheduler cancels a job: SIGTERM to every task.
  for (int rank = 0; rank < 3; ++rank) {
    const pid_t pid = FindRank(dir, rank);
    ASSERT_GT(pid, 0) << "no rank " << rank;
    ::kill(pid, SIGTERM);
  }
  int status = 0;
  ::waitpid(job, &status, 0);
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 3) << "every rank exits with 3";
  const std::string log = Slurp(dir.string() + ".log");
  ASSERT_NE(log.find("INCOMPLETE: continue with --resume"), std::string::npos)
      << "rank 0 did not close the store as interrupted\n" << log;
  EXPECT_FALSE(icestab::ScanJournal(dir, false).torn_tail) << "a clean stop left a torn record";
  EXPECT_NE(Slurp(dir / "manifest.json").find("\"complete\": false"), std::string::npos);
  const Result r = Shell(Icestab() + " run " + file.string() +
                         " --threads 2 --resume --no-report --out " + dir.string());
  ASSERT_EQ(r.exit_code, 0) << r.out;
  ExpectSameStore(dir, single);
}

TEST(Mpi, BadCampaignFileIsReportedOnceWithExitCode1) {
  const fs::path bad = icestab::testing::TempDir() / "bad.toml";
  std::ofstream(bad) << "name = \"bad\"\nkapa = 2\n";
  const Result r = Shell(Mpirun(3) + " run " + bad.string() + " --out " +
                         Fresh("bad_out").string());
  EXPECT_EQ(r.exit_code, 1) << r.out;
  std::size_t n = 0;
  for (std::size_t p = r.out.find("bad input"); p != std::string::npos;
       p = r.out.find("bad input", p + 1)) {
    ++n;
  }
  EXPECT_EQ(n, 1u) << r.out;
  EXPECT_NE(r.out.find(bad.string() + ":2:1: key 'kapa'"), std::string::npos) << r.out;
}

TEST(Mpi, StoreThatCannotBeUsedEndsEveryRankWithExitCode2) {
  const fs::path dir = Fresh("twice");
  const std::string run = " run " + (kSource / "campaigns/smoke.toml").string() +
                          " --threads 1 --no-report --out " + dir.string();
  ASSERT_EQ(Shell(Icestab() + run).exit_code, 0);
  const Result r = Shell(Mpirun(3) + run);  // without --resume: refused by rank 0
  EXPECT_EQ(r.exit_code, 2) << r.out;
  EXPECT_NE(r.out.find("already holds campaign results"), std::string::npos) << r.out;
}

}  // namespace
