// SPDX-License-Identifier: GPL-3.0-or-later
// Campaigns beyond one process without MPI: `icestab run --shard K/N` and `icestab merge`
// (issue 17). The merged store must be the single run's byte for byte (manifest less times);
// merge must refuse what is not one whole campaign.
#include <fcntl.h>
#include <sys/file.h>
#include <sys/wait.h>
#include <unistd.h>

#include <csignal>

#include <algorithm>
#include <cstdlib>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "icestab/campaign/engine.hpp"
#include "icestab/campaign/results_store.hpp"
#include "support/shell.hpp"
#include "support/temp_dir.hpp"

namespace {

namespace fs = std::filesystem;
using Result = icestab::testing::ShellResult;
using icestab::testing::Slurp;
const fs::path kSource(ICESTAB_SOURCE_DIR);
const std::string kSmoke = (kSource / "campaigns/smoke.toml").string();

Result RunIcestab(const std::string& args) {
  return icestab::testing::RunShell(std::string(ICESTAB_EXE) + " " + args);
}

// manifest.json with the values of started_utc and finished_utc blanked: "the same bytes less
// times".
std::string ManifestLessTimes(const fs::path& dir) {
  static const std::regex times("\"(started_utc|finished_utc)\": \"[^\"]*\"");
  return std::regex_replace(Slurp(dir / "manifest.json"), times, "\"$1\": \"\"");
}

fs::path Fresh(const std::string& name) {
  const fs::path p = icestab::testing::TempDir() / name;
  fs::remove_all(p);
  return p;
}

// Runs `args` and expects exit code 0.
void MustRun(const std::string& args) {
  const Result r = RunIcestab(args);
  ASSERT_EQ(r.exit_code, 0) << args << "\n" << r.out;
}

// The single run's store and the three shards of the smoke campaign.
struct SmokeShards {
  fs::path single, shard[3];
};

SmokeShards MakeSmokeShards() {
  SmokeShards s;
  s.single = Fresh("single");
  MustRun("run " + kSmoke + " --threads 1 --no-report --out " + s.single.string());
  for (int k = 0; k < 3; ++k) {
    s.shard[k] = Fresh("shard" + std::to_string(k + 1));
    MustRun("run " + kSmoke + " --threads 1 --shard " + std::to_string(k + 1) + "/3 --out " +
            s.shard[k].string());
  }
  return s;
}

// Every file the issue names, and the time series.
void ExpectSameStore(const fs::path& a, const fs::path& b) {
  for (const char* f : {"runs.csv", "frozen.bin", "frozen.idx", "campaign.toml"}) {
    EXPECT_EQ(Slurp(a / f), Slurp(b / f)) << f << " of " << a << " and " << b;
  }
  EXPECT_FALSE(Slurp(a / "frozen.bin").empty());
  EXPECT_EQ(ManifestLessTimes(a), ManifestLessTimes(b));
  std::vector<std::string> series_a, series_b;
  for (const auto& e : fs::directory_iterator(a / "timeseries")) {
    series_a.push_back(e.path().filename());
  }
  for (const auto& e : fs::directory_iterator(b / "timeseries")) {
    series_b.push_back(e.path().filename());
  }
  std::sort(series_a.begin(), series_a.end());
  std::sort(series_b.begin(), series_b.end());
  EXPECT_EQ(series_a, series_b);
  for (const std::string& f : series_a) {
    EXPECT_EQ(Slurp(a / "timeseries" / f), Slurp(b / "timeseries" / f)) << f;
  }
}

std::string Quoted(const fs::path& p) { return "'" + p.string() + "'"; }

TEST(Shards, ThreeShardsMergedEqualTheSingleRun) {
  const SmokeShards s = MakeSmokeShards();
  // Each shard holds its runs (id mod 3) and says so; 16 runs: 6, 5, 5.
  const int expected[3] = {6, 5, 5};
  for (int k = 0; k < 3; ++k) {
    const std::string runs = Slurp(s.shard[k] / "runs.csv");
    EXPECT_EQ(std::count(runs.begin(), runs.end(), '\n'), expected[k] + 1) << k;
    const std::string m = Slurp(s.shard[k] / "manifest.json");
    EXPECT_NE(m.find("\"index\": " + std::to_string(k + 1)), std::string::npos) << m;
    EXPECT_NE(m.find("\"complete\": true"), std::string::npos) << m;  // the shard's
    EXPECT_FALSE(fs::exists(s.shard[k] / "report")) << "a shard writes no report";
  }
  const fs::path merged = Fresh("merged");
  // Any order of the shards gives the same store.
  const Result r = RunIcestab("merge " + Quoted(s.shard[2]) + " " + Quoted(s.shard[0]) + " " +
                              Quoted(s.shard[1]) + " --out " + Quoted(merged));
  ASSERT_EQ(r.exit_code, 0) << r.out;
  ExpectSameStore(merged, s.single);
  EXPECT_TRUE(fs::exists(merged / "report" / "report.md")) << "merge writes the report";
  // The merged store resumes as a finished one: nothing to do, the same bytes.
  MustRun("run " + kSmoke + " --resume --no-report --out " + Quoted(merged));
  ExpectSameStore(merged, s.single);
}

TEST(Shards, WindowSeriesOfTwoShardsMergeToTheSingleRunsBytes) {
  // With analysis.ltv (tests/report/data/ltv_small.toml: 12 runs) each run's window series
  // travels in its journal record ("ISJ2"); the merge copies the records and rewrites
  // ltv_windows.bin / ltv_windows.idx: the single run's bytes.
  const std::string ltv = (kSource / "tests/report/data/ltv_small.toml").string();
  const fs::path single = Fresh("ltv_single"), a = Fresh("ltv_shard1"), b = Fresh("ltv_shard2"),
                 merged = Fresh("ltv_merged");
  MustRun("run " + ltv + " --threads 1 --no-report --out " + Quoted(single));
  MustRun("run " + ltv + " --threads 2 --shard 1/2 --no-report --out " + Quoted(a));
  MustRun("run " + ltv + " --threads 1 --shard 2/2 --no-report --out " + Quoted(b));
  for (const fs::path& shard : {a, b}) {
    const std::string idx = Slurp(shard / "ltv_windows.idx");
    EXPECT_EQ(std::count(idx.begin(), idx.end(), '\n'), 6 + 1) << shard;  // 6 runs each
  }
  const Result r = RunIcestab("merge " + Quoted(b) + " " + Quoted(a) + " --no-report --out " +
                              Quoted(merged));
  ASSERT_EQ(r.exit_code, 0) << r.out;
  for (const char* f : {"runs.csv", "frozen.bin", "frozen.idx", "ltv_windows.bin",
                        "ltv_windows.idx"}) {
    EXPECT_TRUE(Slurp(merged / f) == Slurp(single / f)) << f << " differs";
  }
  // The merged journal: the shards' records in run-id order, each with its series (the wall
  // times in them differ from the single run's, so the bytes do not compare).
  const icestab::JournalScan scan = icestab::ScanJournal(merged, false);
  ASSERT_EQ(scan.entries.size(), 12u);
  EXPECT_FALSE(scan.torn_tail);
  for (std::size_t i = 0; i < scan.entries.size(); ++i) {
    EXPECT_EQ(scan.entries[i].run_id, static_cast<std::int64_t>(i));
    EXPECT_EQ(scan.entries[i].header_len, 32u);
    EXPECT_EQ(scan.entries[i].windows_len, 8u + 16 * 16);
  }
  EXPECT_EQ(Slurp(single / "ltv_windows.bin").size(), 12u * (8 + 16 * 16));  // 16 windows a run
  EXPECT_EQ(ManifestLessTimes(merged), ManifestLessTimes(single));
  EXPECT_NE(Slurp(merged / "manifest.json").find("\"ltv_windows\": \"icestab-ltv-windows-1\""),
            std::string::npos);
  // The merged store reports like the single one (the series read back and validated; no
  // figures, which are not what is tested here).
  ::setenv("ICESTAB_PYTHON", "/bin/false", 1);
  MustRun("report " + Quoted(merged) + " --out " + Quoted(merged / "r"));
  MustRun("report " + Quoted(single) + " --out " + Quoted(single / "r"));
  ::unsetenv("ICESTAB_PYTHON");
  EXPECT_EQ(Slurp(merged / "r" / "ltv_window_envelope.csv"),
            Slurp(single / "r" / "ltv_window_envelope.csv"));
  EXPECT_FALSE(Slurp(single / "r" / "ltv_window_envelope.csv").empty());
}

TEST(Shards, InterruptedShardIsRefusedThenResumesAndMerges) {
  const SmokeShards s = MakeSmokeShards();
  // Shard 2/3 stopped after 2 of its 5 runs (the engine's test hook), as a killed array task.
  const fs::path partial = Fresh("partial2");
  icestab::EngineOptions o;
  o.out = partial;
  o.threads = 1;
  o.shard = {2, 3};
  o.stop_after = 2;
  const icestab::CampaignOutcome stopped = icestab::RunCampaign(icestab::LoadCampaign(kSmoke), o);
  ASSERT_FALSE(stopped.complete);
  EXPECT_EQ(stopped.total, 5);
  EXPECT_EQ(stopped.done, 2);
  const fs::path merged = Fresh("merged_partial");
  Result r = RunIcestab("merge " + Quoted(s.shard[0]) + " " + Quoted(partial) + " " +
                        Quoted(s.shard[2]) + " --no-report --out " + Quoted(merged));
  EXPECT_EQ(r.exit_code, 2) << r.out;
  EXPECT_NE(r.out.find(partial.string() + " (shard 2/3) is incomplete: 2 of 5 runs"),
            std::string::npos)
      << r.out;
  EXPECT_NE(r.out.find("--shard 2/3 --out " + partial.string() + " --resume"), std::string::npos)
      << r.out;
  EXPECT_FALSE(fs::exists(merged / "manifest.json")) << "a refused merge wrote a store";
  // Resumed as another shard or as the whole campaign: refused.
  r = RunIcestab("run " + kSmoke + " --resume --shard 1/3 --out " + Quoted(partial));
  EXPECT_EQ(r.exit_code, 2) << r.out;
  EXPECT_NE(r.out.find("it holds shard 2/3, not shard 1/3"), std::string::npos) << r.out;
  r = RunIcestab("run " + kSmoke + " --resume --out " + Quoted(partial));
  EXPECT_EQ(r.exit_code, 2) << r.out;
  EXPECT_NE(r.out.find("it holds shard 2/3, not the whole campaign"), std::string::npos) << r.out;
  // Resumed as itself: 3 more runs, then the merge is the single run.
  r = RunIcestab("run " + kSmoke + " --threads 1 --resume --shard 2/3 --out " + Quoted(partial));
  ASSERT_EQ(r.exit_code, 0) << r.out;
  EXPECT_NE(r.out.find("5 of 5 runs done (3 this session"), std::string::npos) << r.out;
  r = RunIcestab("merge " + Quoted(s.shard[0]) + " " + Quoted(partial) + " " +
                 Quoted(s.shard[2]) + " --no-report --out " + Quoted(merged));
  ASSERT_EQ(r.exit_code, 0) << r.out;
  ExpectSameStore(merged, s.single);
}

TEST(Merge, RefusesAMissingShardADuplicateAndAWholeCampaign) {
  const SmokeShards s = MakeSmokeShards();
  const fs::path out = Fresh("refused");
  Result r = RunIcestab("merge " + Quoted(s.shard[0]) + " " + Quoted(s.shard[2]) +
                        " --no-report --out " + Quoted(out));
  EXPECT_EQ(r.exit_code, 2) << r.out;
  EXPECT_NE(r.out.find("shard 2/3 of campaign 'smoke' missing"), std::string::npos) << r.out;
  // The same shard twice (a copy of its folder, as two array tasks with the same index).
  const fs::path copy = Fresh("shard2_copy");
  fs::copy(s.shard[1], copy, fs::copy_options::recursive);
  r = RunIcestab("merge " + Quoted(s.shard[0]) + " " + Quoted(s.shard[1]) + " " + Quoted(copy) +
                 " " + Quoted(s.shard[2]) + " --no-report --out " + Quoted(out));
  EXPECT_EQ(r.exit_code, 2) << r.out;
  EXPECT_NE(r.out.find(copy.string() + " is shard 2/3 again (so is " + s.shard[1].string()),
            std::string::npos)
      << r.out;
  r = RunIcestab("merge " + Quoted(s.single) + " --no-report --out " + Quoted(out));
  EXPECT_EQ(r.exit_code, 2) << r.out;
  EXPECT_NE(r.out.find(s.single.string() + " holds a whole campaign"), std::string::npos) << r.out;
  EXPECT_FALSE(fs::exists(out / "manifest.json"));
  // Into a folder that holds results: refused, the folder untouched.
  const std::string before = Slurp(s.single / "runs.csv");
  r = RunIcestab("merge " + Quoted(s.shard[0]) + " " + Quoted(s.shard[1]) + " " +
                 Quoted(s.shard[2]) + " --no-report --out " + Quoted(s.single));
  EXPECT_EQ(r.exit_code, 2) << r.out;
  EXPECT_NE(r.out.find("already holds campaign results"), std::string::npos) << r.out;
  EXPECT_EQ(Slurp(s.single / "runs.csv"), before);
}

TEST(Merge, RefusesAShardOfAnotherCampaign) {
  const SmokeShards s = MakeSmokeShards();
  // The smoke campaign with another seed: a different campaign of the same shape.
  const fs::path other_file = icestab::testing::TempDir() / "other.toml";
  std::string text = Slurp(kSmoke);
  text.replace(text.find("seed = 7"), 8, "seed = 8");
  text.replace(text.find("aircraft = \"campaigns/"), 22,
               "aircraft = \"" + (kSource / "campaigns").string() + "/");
  std::ofstream(other_file) << text;
  const fs::path other = Fresh("other_shard2");
  MustRun("run " + Quoted(other_file) + " --threads 1 --shard 2/3 --out " + Quoted(other));
  const fs::path out = Fresh("refused_other");
  const Result r = RunIcestab("merge " + Quoted(s.shard[0]) + " " + Quoted(other) + " " +
                              Quoted(s.shard[2]) + " --no-report --out " + Quoted(out));
  EXPECT_EQ(r.exit_code, 2) << r.out;
  EXPECT_NE(r.out.find(other.string() + " is a shard of campaign 'smoke' (campaign_fnv1a64 "),
            std::string::npos)
      << r.out;
  EXPECT_NE(r.out.find("like " + s.shard[0].string()), std::string::npos) << r.out;
  EXPECT_FALSE(fs::exists(out / "manifest.json"));
}

TEST(Merge, RefusesShardsOfAnotherIcestabVersion) {
  const SmokeShards s = MakeSmokeShards();
  // Shard 3/3 as another icestab would have written it: its manifest names another commit.
  const fs::path other = Fresh("shard3_other_version");
  fs::copy(s.shard[2], other, fs::copy_options::recursive);
  std::string m = Slurp(other / "manifest.json");
  const std::regex commit("\"git_commit\": \"[^\"]*\"");
  ASSERT_TRUE(std::regex_search(m, commit)) << m;
  m = std::regex_replace(m, commit, "\"git_commit\": \"0123456789ab\"");
  std::ofstream(other / "manifest.json", std::ios::binary) << m;
  const fs::path out = Fresh("refused_version");
  const Result r = RunIcestab("merge " + Quoted(s.shard[0]) + " " + Quoted(s.shard[1]) + " " +
                              Quoted(other) + " --no-report --out " + Quoted(out));
  EXPECT_EQ(r.exit_code, 2) << r.out;
  EXPECT_NE(r.out.find(other.string() + " was run by icestab 0123456789ab"), std::string::npos)
      << r.out;
  EXPECT_FALSE(fs::exists(out / "manifest.json"));
}

TEST(Shards, BadShardFlagIsBadInputNamingTheFlag) {
  for (const char* given : {"4/3", "0/3", "3", "a/b", "1/0", "2/3x"}) {
    const fs::path dir = Fresh("bad_shard");
    const Result r = RunIcestab("run " + kSmoke + " --shard " + given + " --out " + Quoted(dir));
    EXPECT_EQ(r.exit_code, 1) << given << "\n" << r.out;
    EXPECT_NE(r.out.find("key '--shard': not a shard; given: " + std::string(given) +
                         "; allowed: K/N with integers 1 <= K <= N"),
              std::string::npos)
        << r.out;
    EXPECT_FALSE(fs::exists(dir / "journal.bin")) << "a bad flag started the campaign";
  }
}

// Issue 18: no lock — two writers into one store. `merge --out` takes the store's lock too: with
// another process holding OUT/.lock (as `icestab run` does), merge exits 2 naming its pid and
// writes nothing; once the holder is gone, the merge goes through.
TEST(Shards, MergeIntoAStoreAnotherProcessHoldsIsRefusedNamingItsPid) {
  const SmokeShards s = MakeSmokeShards();
  const fs::path out = Fresh("merge_locked");
  fs::create_directories(out);
  const std::string lock = (out / ".lock").string();
  int ready[2];
  ASSERT_EQ(::pipe(ready), 0);
  const pid_t holder = fork();
  ASSERT_GE(holder, 0);
  if (holder == 0) {  // only async-signal-safe calls after fork
    const int fd = ::open(lock.c_str(), O_RDWR | O_CREAT, 0644);
    if (fd < 0 || ::flock(fd, LOCK_EX) != 0) _exit(1);
    char pid[32];
    int n = 0;
    for (pid_t p = ::getpid(); p > 0; p /= 10) pid[n++] = static_cast<char>('0' + p % 10);
    char text[33];
    for (int i = 0; i < n; ++i) text[i] = pid[n - 1 - i];
    text[n] = '\n';
    if (::write(fd, text, static_cast<std::size_t>(n + 1)) != n + 1) _exit(1);
    if (::write(ready[1], "x", 1) != 1) _exit(1);
    for (;;) ::pause();
  }
  ::close(ready[1]);
  char x = 0;
  ASSERT_EQ(::read(ready[0], &x, 1), 1) << "the lock holder did not start";
  const std::string merge = "merge " + Quoted(s.shard[0]) + " " + Quoted(s.shard[1]) + " " +
                            Quoted(s.shard[2]) + " --no-report --out " + Quoted(out);
  const Result refused = RunIcestab(merge);
  EXPECT_EQ(refused.exit_code, 2) << refused.out;
  EXPECT_NE(refused.out.find("pid " + std::to_string(holder)), std::string::npos) << refused.out;
  EXPECT_NE(refused.out.find(lock), std::string::npos) << refused.out;
  EXPECT_FALSE(fs::exists(out / "journal.bin"));
  EXPECT_FALSE(fs::exists(out / "manifest.json"));
  ::kill(holder, SIGKILL);
  ::waitpid(holder, nullptr, 0);
  const Result merged = RunIcestab(merge);
  ASSERT_EQ(merged.exit_code, 0) << merged.out;
  ExpectSameStore(out, s.single);
}

}  // namespace
