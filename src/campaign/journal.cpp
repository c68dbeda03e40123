// SPDX-License-Identifier: GPL-3.0-or-later
#include "icestab/campaign/journal.hpp"

#include <array>
#include <cerrno>
#include <cstring>
#include <stdexcept>
#include <system_error>

#include <fcntl.h>
#include <unistd.h>

#include "binary.hpp"
#include "icestab/common/io.hpp"
#include "icestab/common/text.hpp"

namespace icestab {

using binary::Get;
using binary::Put;

namespace {

namespace fs = std::filesystem;

// Record: u32 magic, i64 run_id, u32 row_len, u32 timing_len, u32 frozen_len, u32 crc, then
// the payload row ‖ timing ‖ frozen; crc = CRC-32 of (CRC-32 of the 24 header bytes before it)
// followed by the payload.
constexpr std::uint32_t kJournalMagic = 0x524A5349;  // "ISJR"
constexpr std::size_t kJournalHeader = 4 + 8 + 4 + 4 + 4 + 4;

// CRC-32 (IEEE 802.3, reflected, as zlib).
std::uint32_t Crc32(const char* data, std::size_t n) {
  static const std::array<std::uint32_t, 256> table = [] {
    std::array<std::uint32_t, 256> t{};
    for (std::uint32_t i = 0; i < 256; ++i) {
      std::uint32_t c = i;
      for (int k = 0; k < 8; ++k) c = (c & 1) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
      t[i] = c;
    }
    return t;
  }();
  std::uint32_t c = 0xFFFFFFFFu;
  for (std::size_t i = 0; i < n; ++i) {
    c = table[(c ^ static_cast<unsigned char>(data[i])) & 0xFF] ^ (c >> 8);
  }
  return c ^ 0xFFFFFFFFu;
}

}  // namespace

JournalWriter::JournalWriter(const fs::path& dir) : path_(dir / "journal.bin") {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) throw std::runtime_error("cannot create " + dir.string() + ": " + ec.message());
  fd_ = FileDescriptor(::open(path_.c_str(), O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0644));
  if (!fd_.ok()) {
    throw std::runtime_error("cannot open " + path_.string() + " for writing: " +
                             std::strerror(errno));
  }
}

JournalWriter::~JournalWriter() {
  if (fd_.ok()) ::fsync(fd_.get());
}

std::string EncodeJournalRecord(const RunRow& row, double wall_s, std::string_view frozen_blob) {
  std::string timing;
  AppendExact(wall_s, &timing);
  const std::string row_text = FormatRunRow(row);
  std::string record;
  record.reserve(kJournalHeader + row_text.size() + timing.size() + frozen_blob.size());
  Put<std::uint32_t>(&record, kJournalMagic);
  Put<std::int64_t>(&record, row.run_id);
  Put<std::uint32_t>(&record, static_cast<std::uint32_t>(row_text.size()));
  Put<std::uint32_t>(&record, static_cast<std::uint32_t>(timing.size()));
  Put<std::uint32_t>(&record, static_cast<std::uint32_t>(frozen_blob.size()));
  const std::uint32_t header_crc = Crc32(record.data(), record.size());
  std::string checked;
  checked.reserve(4 + row_text.size() + timing.size() + frozen_blob.size());
  Put<std::uint32_t>(&checked, header_crc);
  checked.append(row_text).append(timing).append(frozen_blob);
  Put<std::uint32_t>(&record, Crc32(checked.data(), checked.size()));
  record.append(checked, 4);
  return record;
}

bool CheckJournalRecord(std::string_view bytes, std::int64_t* run_id,
                        std::size_t* record_bytes) {
  if (bytes.size() < kJournalHeader) return false;
  const char* b = bytes.data();
  if (Get<std::uint32_t>(b) != kJournalMagic) return false;
  const std::uint64_t n = static_cast<std::uint64_t>(Get<std::uint32_t>(b + 12)) +
                          Get<std::uint32_t>(b + 16) + Get<std::uint32_t>(b + 20);
  if (kJournalHeader + n > bytes.size()) return false;
  std::string checked;
  checked.reserve(4 + n);
  Put<std::uint32_t>(&checked, Crc32(b, 24));
  checked.append(b + kJournalHeader, n);
  if (Crc32(checked.data(), checked.size()) != Get<std::uint32_t>(b + 24)) return false;
  *run_id = Get<std::int64_t>(b + 4);
  *record_bytes = kJournalHeader + n;
  return true;
}

void JournalWriter::Append(const RunRow& row, double wall_s, std::string_view frozen_blob) {
  AppendEncoded(EncodeJournalRecord(row, wall_s, frozen_blob));
}

void JournalWriter::AppendEncoded(std::string_view record) {
  WriteAll(fd_.get(), record.data(), record.size(), path_);
}

void JournalWriter::Sync() {
  if (::fsync(fd_.get()) != 0) {
    throw FileError("cannot flush " + path_.string() + ": " + std::strerror(errno), false);
  }
}

JournalScan ScanJournal(const fs::path& dir, bool truncate_torn) {
  JournalScan scan;
  const fs::path path = dir / "journal.bin";
  const PositionalFile file(path);
  if (!file.ok()) return scan;
  scan.file_bytes = file.size();
  std::uint64_t p = 0;
  std::string header, payload;
  while (p + kJournalHeader <= scan.file_bytes) {
    if (!file.Read(p, kJournalHeader, &header)) break;
    const char* b = header.data();
    if (Get<std::uint32_t>(b) != kJournalMagic) break;
    JournalScan::Entry e;
    e.run_id = Get<std::int64_t>(b + 4);
    e.row_len = Get<std::uint32_t>(b + 12);
    e.timing_len = Get<std::uint32_t>(b + 16);
    e.frozen_len = Get<std::uint32_t>(b + 20);
    const std::uint32_t crc = Get<std::uint32_t>(b + 24);
    const std::uint64_t n = static_cast<std::uint64_t>(e.row_len) + e.timing_len + e.frozen_len;
    if (p + kJournalHeader + n > scan.file_bytes) break;
    if (!file.Read(p + kJournalHeader, n, &payload)) break;
    std::uint32_t check = Crc32(b, 24);
    payload.insert(0, reinterpret_cast<const char*>(&check), 4);
    check = Crc32(payload.data(), payload.size());
    if (check != crc) break;
    e.offset = p + kJournalHeader;
    scan.entries.push_back(e);
    p += kJournalHeader + n;
  }
  scan.valid_bytes = p;
  scan.torn_tail = p != scan.file_bytes;
  if (scan.torn_tail && truncate_torn) {
    if (::truncate(path.c_str(), static_cast<off_t>(p)) != 0) {
      throw std::runtime_error("cannot truncate the torn tail of " + path.string() + ": " +
                               std::strerror(errno));
    }
  }
  return scan;
}

}  // namespace icestab
