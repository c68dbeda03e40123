// SPDX-License-Identifier: GPL-3.0-or-later
// The journal's scan on damaged and hostile journals (docs/results-format.md, "The store's
// guarantees", "The journal"): ScanJournal against a reference scan written here from the
// documented rule with CheckJournalRecord (a record checks by its own bytes and CRC), on random
// damage, and on a region of thousands of fake record headers whose lengths reach the end of
// the file (issue 18: the resynchronisation CRC-checked each fake's claimed payload, quadratic
// in the region's size).
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <random>
#include <string>
#include <string_view>
#include <vector>

#include <gtest/gtest.h>

#include "icestab/campaign/journal.hpp"
#include "icestab/campaign/run_row.hpp"
#include "support/temp_dir.hpp"

namespace icestab {
namespace {

namespace fs = std::filesystem;

void Spit(const fs::path& p, const std::string& bytes) {
  std::ofstream(p, std::ios::binary | std::ios::trunc) << bytes;
}

std::string Slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

std::uint32_t U32(const std::string& b, std::size_t at) {
  std::uint32_t v = 0;
  std::memcpy(&v, b.data() + at, 4);
  return v;
}

void PutU32(std::string* b, std::size_t at, std::uint32_t v) { std::memcpy(b->data() + at, &v, 4); }

// A record of run `id` with `frozen` as its frozen blob and, when not empty, `windows` as its
// window series ("ISJ2").
std::string Record(std::int64_t id, const std::string& frozen, const std::string& windows = {}) {
  RunRow row;
  row.run_id = id;
  row.variant = "v";
  row.status = "ok";
  row.controller = "ars_lqr";
  return EncodeJournalRecord(row, 0.25 * static_cast<double>(id), frozen, windows);
}

// A fake record header: the magic ("ISJ2" when `two`), run
// id 7, a row length making the claimed record `claimed` bytes long, a CRC that does not check.
std::string FakeHeader(bool two, std::uint64_t claimed) {
  const std::size_t header = two ? 32 : 28;
  std::string h(header, '\0');
  std::memcpy(h.data(), two ? "ISJ2" : "ISJR", 4);
  const std::int64_t id = 7;
  std::memcpy(h.data() + 4, &id, 8);
  PutU32(&h, 12, static_cast<std::uint32_t>(claimed - header));
  PutU32(&h, header - 4, 0xDEADBEEFu);
  return h;
}

// The documented scan, written directly: at p, a record that checks (CheckJournalRecord on the
// bytes from p) is an entry; otherwise the first later offset where one checks ends a damaged
// region; none: the rest is a torn tail.
struct Reference {
  std::vector<std::pair<std::uint64_t, std::int64_t>> entries;  // (record offset, run id)
  std::vector<JournalScan::Damage> damaged;
  std::uint64_t valid_bytes = 0;
  bool torn_tail = false;
};

Reference ReferenceScan(const std::string& j) {
  Reference r;
  const std::string_view all(j);
  std::uint64_t p = 0;
  std::int64_t id = 0;
  std::size_t n = 0;
  while (p < j.size()) {
    if (CheckJournalRecord(all.substr(p), &id, &n)) {
      r.entries.emplace_back(p, id);
      p += n;
      continue;
    }
    std::uint64_t q = p + 1;
    while (q < j.size() && !CheckJournalRecord(all.substr(q), &id, &n)) ++q;
    if (q >= j.size()) break;
    JournalScan::Damage d;
    d.offset = p;
    d.bytes = q - p;
    // One record when its header (the documented layout) claims exactly the region.
    const bool one = j.compare(p, 4, "ISJR") == 0 || j.compare(p, 4, "ISJ2") == 0;
    const std::size_t header = j.compare(p, 4, "ISJ2") == 0 ? 32 : 28;
    if (one && d.bytes >= header) {
      const std::uint64_t claimed = header + std::uint64_t{U32(j, p + 12)} + U32(j, p + 16) +
                                    U32(j, p + 20) + (header == 32 ? U32(j, p + 24) : 0);
      if (claimed == d.bytes) {
        d.records = 1;
        std::memcpy(&d.run_id, j.data() + p + 4, 8);
      }
    }
    r.damaged.push_back(d);
    p = q;
  }
  r.valid_bytes = p;
  r.torn_tail = p != j.size();
  return r;
}

void ExpectScanIsTheReference(const fs::path& dir, const std::string& journal,
                              const std::string& what) {
  Spit(dir / "journal.bin", journal);
  const JournalScan scan = ScanJournal(dir, false);
  const Reference ref = ReferenceScan(journal);
  ASSERT_EQ(scan.entries.size(), ref.entries.size()) << what;
  for (std::size_t i = 0; i < ref.entries.size(); ++i) {
    EXPECT_EQ(scan.entries[i].offset - scan.entries[i].header_len, ref.entries[i].first) << what;
    EXPECT_EQ(scan.entries[i].run_id, ref.entries[i].second) << what;
  }
  ASSERT_EQ(scan.damaged.size(), ref.damaged.size()) << what;
  for (std::size_t i = 0; i < ref.damaged.size(); ++i) {
    EXPECT_EQ(scan.damaged[i].offset, ref.damaged[i].offset) << what << " region " << i;
    EXPECT_EQ(scan.damaged[i].bytes, ref.damaged[i].bytes) << what << " region " << i;
    EXPECT_EQ(scan.damaged[i].records, ref.damaged[i].records) << what << " region " << i;
    EXPECT_EQ(scan.damaged[i].run_id, ref.damaged[i].run_id) << what << " region " << i;
  }
  EXPECT_EQ(scan.valid_bytes, ref.valid_bytes) << what;
  EXPECT_EQ(scan.torn_tail, ref.torn_tail) << what;
  EXPECT_EQ(scan.file_bytes, journal.size()) << what;
}

TEST(Journal, ScanOfRandomlyDamagedJournalsIsTheDocumentedScan) {
  // 300 journals of 12 records (frozen blobs of random bytes with record magics in them, some
  // with window series), each damaged 1-3 times: a byte flipped, a fake header inserted whose
  // claimed record ends at a record boundary, at the end of the file, anywhere or past the end,
  // a range deleted, the tail cut.
  const fs::path dir = icestab::testing::TempDir() / "journal_random_damage";
  fs::create_directories(dir);
  std::mt19937_64 rng(18);
  const auto uniform = [&rng](std::uint64_t lo, std::uint64_t hi) {  // [lo, hi]
    return std::uniform_int_distribution<std::uint64_t>(lo, hi)(rng);
  };
  int damaged_journals = 0;
  for (int trial = 0; trial < 300; ++trial) {
    std::string journal;
    std::vector<std::uint64_t> boundaries{0};
    for (int r = 0; r < 12; ++r) {
      std::string frozen(uniform(0, 600), '\0');
      for (char& c : frozen) c = static_cast<char>(uniform(0, 255));
      if (frozen.size() > 8 && uniform(0, 1)) frozen.replace(uniform(0, frozen.size() - 5), 4, "ISJR");
      std::string windows;
      if (uniform(0, 2) == 0) windows = std::string(8 + 16 * uniform(0, 3), 'w');
      journal += Record(r, frozen, windows);
      boundaries.push_back(journal.size());
    }
    const int damages = static_cast<int>(uniform(1, 3));
    for (int k = 0; k < damages; ++k) {
      switch (uniform(0, 5)) {
        case 0:  // a byte flipped
          journal[uniform(0, journal.size() - 1)] ^= static_cast<char>(1u << uniform(0, 7));
          break;
        case 1: {  // a fake record ending exactly at a later record boundary
          // (the boundaries as written: earlier damage may have moved or cut them)
          std::vector<std::uint64_t> within;
          for (std::uint64_t b : boundaries) {
            if (b <= journal.size()) within.push_back(b);
          }
          const std::size_t b = uniform(0, within.size() - 2);
          const std::uint64_t end = within[uniform(b + 1, within.size() - 1)];
          const bool two = uniform(0, 1) == 1;
          const std::uint64_t at = within[b];
          journal.insert(at, FakeHeader(two, end - at + (two ? 32 : 28)));
          break;
        }
        case 2: {  // a fake record claiming up to the end of the file
          const std::uint64_t at = uniform(0, journal.size());
          journal.insert(at, FakeHeader(false, journal.size() - at + 28));
          break;
        }
        case 3: {  // a fake record claiming a random length, maybe past the end
          const std::uint64_t at = uniform(0, journal.size());
          journal.insert(at, FakeHeader(uniform(0, 1) == 1, uniform(32, 2 * journal.size())));
          break;
        }
        case 4: {  // a range deleted
          const std::uint64_t at = uniform(0, journal.size() - 1);
          journal.erase(at, uniform(1, 200));
          break;
        }
        default:  // the tail cut
          journal.resize(uniform(journal.size() / 2, journal.size() - 1));
          break;
      }
    }
    const Reference ref = ReferenceScan(journal);
    damaged_journals += !ref.damaged.empty();
    ExpectScanIsTheReference(dir, journal, "trial " + std::to_string(trial));
    if (HasFatalFailure()) return;
  }
  // The cases are not all torn tails: most journals have damage followed by valid records.
  EXPECT_GT(damaged_journals, 150);
}

// `valid` records, then `fakes` fake headers, each claiming a record up to the end of the file
// (the most a fake can make a resynchronisation read), then `after` valid records (none: the
// fakes are a torn tail). Returns the journal; *region receives where the fakes are.
std::string HostileJournal(int fakes, int after, std::uint64_t* region_offset,
                           std::uint64_t* region_bytes) {
  const std::string first = Record(0, std::string(300, 'f'));
  std::string tail;
  for (int r = 1; r <= after; ++r) tail += Record(r, std::string(200 + r, 'g'), std::string(24, 'w'));
  std::vector<bool> two(static_cast<std::size_t>(fakes));
  std::uint64_t fake_bytes = 0;
  for (int i = 0; i < fakes; ++i) {
    two[i] = i % 7 == 3;
    fake_bytes += two[i] ? 32 : 28;
  }
  const std::uint64_t total = first.size() + fake_bytes + tail.size();
  std::string j = first;
  for (int i = 0; i < fakes; ++i) j += FakeHeader(two[i], total - j.size());
  *region_offset = first.size();
  *region_bytes = fake_bytes;
  return j + tail;
}

TEST(Journal, AHostileRegionOfFakeHeadersIsSkippedToTheNextValidRecord) {
  const fs::path dir = icestab::testing::TempDir() / "journal_hostile";
  fs::create_directories(dir);
  std::uint64_t offset = 0, bytes = 0;
  const std::string journal = HostileJournal(4000, 2, &offset, &bytes);
  ASSERT_GT(bytes, 100'000u);
  Spit(dir / "journal.bin", journal);
  const JournalScan scan = ScanJournal(dir, false);
  ASSERT_EQ(scan.entries.size(), 3u);
  for (int r = 0; r < 3; ++r) EXPECT_EQ(scan.entries[r].run_id, r);
  ASSERT_EQ(scan.damaged.size(), 1u);
  EXPECT_EQ(scan.damaged[0].offset, offset);
  EXPECT_EQ(scan.damaged[0].bytes, bytes);
  EXPECT_EQ(scan.damaged[0].records, 0);  // the first fake claims up to the end of the file
  EXPECT_FALSE(scan.torn_tail);
  EXPECT_EQ(scan.valid_bytes, journal.size());
  // Repaired: the journal is its three records.
  const JournalScan repaired = ScanJournal(dir, true);
  EXPECT_TRUE(repaired.repaired);
  EXPECT_EQ(repaired.entries.size(), 3u);
  EXPECT_EQ(Slurp(dir / "journal.bin"), journal.substr(0, offset) + journal.substr(offset + bytes));
  EXPECT_TRUE(ScanJournal(dir, false).damaged.empty());
}

TEST(Journal, HostileFakeHeadersAtTheEndAreATornTail) {
  const fs::path dir = icestab::testing::TempDir() / "journal_hostile_tail";
  fs::create_directories(dir);
  std::uint64_t offset = 0, bytes = 0;
  const std::string journal = HostileJournal(4000, 0, &offset, &bytes);
  Spit(dir / "journal.bin", journal);
  const JournalScan scan = ScanJournal(dir, false);
  ASSERT_EQ(scan.entries.size(), 1u);
  EXPECT_TRUE(scan.damaged.empty());
  EXPECT_TRUE(scan.torn_tail);
  EXPECT_EQ(scan.valid_bytes, offset);
  EXPECT_TRUE(ScanJournal(dir, true).repaired);
  EXPECT_EQ(fs::file_size(dir / "journal.bin"), offset);
}

TEST(Journal, HostileJournalsAreTheDocumentedScan) {
  // The hostile regions against the reference too, small enough for its direct search.
  const fs::path dir = icestab::testing::TempDir() / "journal_hostile_reference";
  fs::create_directories(dir);
  for (int after : {0, 1, 3}) {
    std::uint64_t offset = 0, bytes = 0;
    ExpectScanIsTheReference(dir, HostileJournal(300, after, &offset, &bytes),
                             "after " + std::to_string(after));
  }
}

}  // namespace
}  // namespace icestab
