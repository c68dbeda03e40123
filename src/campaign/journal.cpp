// SPDX-License-Identifier: GPL-3.0-or-later
#include "icestab/campaign/journal.hpp"

#include <algorithm>
#include <array>
#include <cerrno>
#include <cstring>
#include <optional>
#include <stdexcept>
#include <system_error>
#include <vector>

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

// Record: u32 magic, i64 run_id, u32 row_len, u32 timing_len, u32 frozen_len, [u32 windows_len,]
// u32 crc, then the payload row ‖ timing ‖ frozen [‖ windows]; crc = CRC-32 of (CRC-32 of the
// header bytes before it) followed by the payload. "ISJR" records have no window series (28-byte
// header), "ISJ2" records one (32 bytes): a store without the time-varying analysis is written
// in the first format only, byte for byte as before the series were kept.
constexpr std::uint32_t kJournalMagic = 0x524A5349;    // "ISJR"
constexpr std::uint32_t kJournalMagic2 = 0x324A5349;   // "ISJ2"
constexpr std::size_t kJournalHeader = 4 + 8 + 4 + 4 + 4 + 4;
constexpr std::size_t kJournalHeader2 = kJournalHeader + 4;

// A record's header as read from `b` (at least kJournalHeader bytes; kJournalHeader2 for an
// "ISJ2" record, which `available` must allow): false when the magic is neither.
bool ParseHeader(const char* b, std::size_t available, JournalScan::Entry* e,
                 std::uint32_t* crc) {
  const std::uint32_t magic = Get<std::uint32_t>(b);
  if (magic != kJournalMagic && magic != kJournalMagic2) return false;
  e->header_len = static_cast<std::uint32_t>(magic == kJournalMagic ? kJournalHeader
                                                                    : kJournalHeader2);
  if (available < e->header_len) return false;
  e->run_id = Get<std::int64_t>(b + 4);
  e->row_len = Get<std::uint32_t>(b + 12);
  e->timing_len = Get<std::uint32_t>(b + 16);
  e->frozen_len = Get<std::uint32_t>(b + 20);
  e->windows_len = magic == kJournalMagic ? 0 : Get<std::uint32_t>(b + 24);
  *crc = Get<std::uint32_t>(b + e->header_len - 4);
  return true;
}

// CRC-32 (IEEE 802.3, reflected, as zlib) as register arithmetic. The CRC of bytes D is
// Crc32Update(0xFFFFFFFF, D) ^ 0xFFFFFFFF. The update is affine in the register:
// Crc32Update(r, D) = ShiftCrc(r, |D|) ^ Crc32Update(0, D), where ShiftCrc(r, n) is r after n
// zero bytes, i.e. r·x^(8n) modulo the polynomial (zlib's crc32_combine is this identity). So
// the CRC of any range of a file follows from the registers of two prefixes (PrefixCrc).
constexpr std::uint32_t kCrcPolynomial = 0xEDB88320u;  // reflected: bit 31 is x^0

std::uint32_t Crc32Update(std::uint32_t reg, const char* data, std::size_t n) {
  static const std::array<std::uint32_t, 256> table = [] {
    std::array<std::uint32_t, 256> t{};
    for (std::uint32_t i = 0; i < 256; ++i) {
      std::uint32_t c = i;
      for (int k = 0; k < 8; ++k) c = (c & 1) ? kCrcPolynomial ^ (c >> 1) : c >> 1;
      t[i] = c;
    }
    return t;
  }();
  for (std::size_t i = 0; i < n; ++i) {
    reg = table[(reg ^ static_cast<unsigned char>(data[i])) & 0xFF] ^ (reg >> 8);
  }
  return reg;
}

std::uint32_t Crc32(const char* data, std::size_t n) {
  return Crc32Update(0xFFFFFFFFu, data, n) ^ 0xFFFFFFFFu;
}

// a·b modulo the CRC polynomial, both in the reflected order: a's bit 31 − k is the
// coefficient of x^k, and b is multiplied by x (a right shift, reduced) once per bit.
std::uint32_t MultiplyModPolynomial(std::uint32_t a, std::uint32_t b) {
  std::uint32_t product = 0;
  for (std::uint32_t bit = 1u << 31; bit != 0; bit >>= 1) {
    if (a & bit) product ^= b;
    b = (b & 1) ? (b >> 1) ^ kCrcPolynomial : b >> 1;
  }
  return product;
}

// The register `reg` after `bytes` zero bytes: reg·x^(8·bytes), x^(8·bytes) made from the
// squares x^(2^k) for the bits of 8·bytes.
std::uint32_t ShiftCrc(std::uint32_t reg, std::uint64_t bytes) {
  static const std::array<std::uint32_t, 67> x_to_2_to_k = [] {  // x^(2^k), k < 3 + 64
    std::array<std::uint32_t, 67> t{};
    t[0] = 1u << 30;  // x^1
    for (std::size_t k = 1; k < t.size(); ++k) t[k] = MultiplyModPolynomial(t[k - 1], t[k - 1]);
    return t;
  }();
  std::uint32_t power = 1u << 31;  // x^0
  for (std::size_t k = 3; bytes != 0; bytes >>= 1, ++k) {
    if (bytes & 1) power = MultiplyModPolynomial(x_to_2_to_k[k], power);
  }
  return MultiplyModPolynomial(power, reg);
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

std::string EncodeJournalRecord(const RunRow& row, double wall_s, std::string_view frozen_blob,
                                std::string_view ltv_windows_blob) {
  std::string timing;
  AppendExact(wall_s, &timing);
  const std::string row_text = FormatRunRow(row);
  const bool windows = !ltv_windows_blob.empty();
  const std::size_t payload =
      row_text.size() + timing.size() + frozen_blob.size() + ltv_windows_blob.size();
  std::string record;
  record.reserve((windows ? kJournalHeader2 : kJournalHeader) + payload);
  Put<std::uint32_t>(&record, windows ? kJournalMagic2 : kJournalMagic);
  Put<std::int64_t>(&record, row.run_id);
  Put<std::uint32_t>(&record, static_cast<std::uint32_t>(row_text.size()));
  Put<std::uint32_t>(&record, static_cast<std::uint32_t>(timing.size()));
  Put<std::uint32_t>(&record, static_cast<std::uint32_t>(frozen_blob.size()));
  if (windows) Put<std::uint32_t>(&record, static_cast<std::uint32_t>(ltv_windows_blob.size()));
  const std::uint32_t header_crc = Crc32(record.data(), record.size());
  std::string checked;
  checked.reserve(4 + payload);
  Put<std::uint32_t>(&checked, header_crc);
  checked.append(row_text).append(timing).append(frozen_blob).append(ltv_windows_blob);
  Put<std::uint32_t>(&record, Crc32(checked.data(), checked.size()));
  record.append(checked, 4);
  return record;
}

bool CheckJournalRecord(std::string_view bytes, std::int64_t* run_id,
                        std::size_t* record_bytes) {
  if (bytes.size() < kJournalHeader) return false;
  const char* b = bytes.data();
  JournalScan::Entry e;
  std::uint32_t crc = 0;
  if (!ParseHeader(b, bytes.size(), &e, &crc)) return false;
  const std::uint64_t n = e.payload_len();
  if (e.header_len + n > bytes.size()) return false;
  std::string checked;
  checked.reserve(4 + n);
  Put<std::uint32_t>(&checked, Crc32(b, e.header_len - 4));
  checked.append(b + e.header_len, n);
  if (Crc32(checked.data(), checked.size()) != crc) return false;
  *run_id = e.run_id;
  *record_bytes = e.header_len + n;
  return true;
}

void JournalWriter::Append(const RunRow& row, double wall_s, std::string_view frozen_blob,
                           std::string_view ltv_windows_blob) {
  AppendEncoded(EncodeJournalRecord(row, wall_s, frozen_blob, ltv_windows_blob));
}

void JournalWriter::AppendEncoded(std::string_view record) {
  WriteAll(fd_.get(), record.data(), record.size(), path_);
}

void JournalWriter::Sync() {
  if (::fsync(fd_.get()) != 0) {
    throw FileError("cannot flush " + path_.string() + ": " + std::strerror(errno), false);
  }
}

namespace {

// The record at `p` of `file` (`size` bytes) when it is whole and its CRC checks: its entry
// (offset of the payload), else nothing. `header`, `payload`: scratch.
bool ValidRecordAt(const PositionalFile& file, std::uint64_t size, std::uint64_t p,
                   JournalScan::Entry* e, std::string* header, std::string* payload) {
  if (p + kJournalHeader > size) return false;
  const std::size_t available =
      static_cast<std::size_t>(std::min<std::uint64_t>(kJournalHeader2, size - p));
  if (!file.Read(p, available, header)) return false;
  std::uint32_t crc = 0;
  if (!ParseHeader(header->data(), available, e, &crc)) return false;
  const std::uint64_t n = e->payload_len();
  if (p + e->header_len + n > size) return false;
  if (!file.Read(p + e->header_len, n, payload)) return false;
  std::uint32_t check = Crc32(header->data(), e->header_len - 4);
  payload->insert(0, reinterpret_cast<const char*>(&check), 4);
  if (Crc32(payload->data(), payload->size()) != crc) return false;
  e->offset = p + e->header_len;
  return true;
}

// The raw CRC registers of a file's bytes from `origin` on, R(i) = Crc32Update(0, bytes
// [origin, i)), kept every kStride bytes as the file is read forward (in chunks, each byte
// once), so that the CRC of any range after the origin costs at most kStride bytes of CRC and
// a few multiplications, however long the range: checking many overlapping candidate records
// (a hostile journal's fake headers, each claiming a record up to the end of the file) reads
// the file once instead of once per candidate. Memory: 4 bytes per kStride bytes.
class PrefixCrc {
 public:
  PrefixCrc(const PositionalFile& file, std::uint64_t size, std::uint64_t origin)
      : file_(file), size_(size), origin_(origin), marks_{0} {}

  // R(i), origin ≤ i ≤ size; false when the file cannot be read.
  bool At(std::uint64_t i, std::uint32_t* reg) {
    const std::uint64_t j = (i - origin_) / kStride;
    while (marks_.size() <= j) {  // read forward a chunk of whole strides
      const std::uint64_t from = origin_ + (marks_.size() - 1) * kStride;
      const std::uint64_t strides = std::min<std::uint64_t>(kChunk / kStride, (size_ - from) / kStride);
      if (strides == 0 || !file_.Read(from, static_cast<std::size_t>(strides * kStride), &chunk_)) {
        return false;
      }
      for (std::uint64_t s = 0; s < strides; ++s) {
        marks_.push_back(Crc32Update(marks_.back(), chunk_.data() + s * kStride, kStride));
      }
    }
    const std::uint64_t base = origin_ + j * kStride;
    *reg = marks_[j];
    if (i == base) return true;
    if (!file_.Read(base, static_cast<std::size_t>(i - base), &chunk_)) return false;
    *reg = Crc32Update(*reg, chunk_.data(), chunk_.size());
    return true;
  }

 private:
  static constexpr std::uint64_t kStride = 256;
  static constexpr std::size_t kChunk = 1 << 20;
  const PositionalFile& file_;
  std::uint64_t size_, origin_;
  std::vector<std::uint32_t> marks_;  // R(origin + j·kStride)
  std::string chunk_;
};

// Whether the record at `p` whose header `b` parsed as `e` with CRC `crc` checks (its payload
// whole in the file, CRC-32 of (CRC-32 of the header before the CRC) ‖ payload equal to `crc`),
// from the prefix registers: CRC = ShiftCrc(u ^ R(s), end − s) ^ R(end) ^ 0xFFFFFFFF, with u
// the register after the header's CRC bytes and s, end the payload's range. False also when the
// file cannot be read.
bool RecordChecks(PrefixCrc* prefix, std::uint64_t size, std::uint64_t p, const char* b,
                  const JournalScan::Entry& e, std::uint32_t crc) {
  const std::uint64_t start = p + e.header_len, end = start + e.payload_len();
  if (end > size) return false;
  const std::uint32_t header_crc = Crc32(b, e.header_len - 4);
  char header_crc_bytes[4];
  std::memcpy(header_crc_bytes, &header_crc, 4);
  const std::uint32_t after_header = Crc32Update(0xFFFFFFFFu, header_crc_bytes, 4);
  std::uint32_t at_start = 0, at_end = 0;
  if (!prefix->At(start, &at_start) || !prefix->At(end, &at_end)) return false;
  return (ShiftCrc(after_header ^ at_start, end - start) ^ at_end ^ 0xFFFFFFFFu) == crc;
}

// The first offset at or after `from` where a valid record begins (a magic "ISJR" or "ISJ2"
// whose record checks), or `size` when there is none: where a scan resynchronises after a
// damaged record. Each byte is searched once (the file read in blocks, each block's headers
// parsed from it) and each candidate checked from `prefix` (PrefixCrc, origin ≤ from), so
// that a region of fake headers costs time linear in the file, not in the sum of the lengths
// they claim. *e receives the record's entry.
std::uint64_t NextValidRecord(const PositionalFile& file, std::uint64_t size, std::uint64_t from,
                              PrefixCrc* prefix, JournalScan::Entry* e) {
  constexpr std::size_t kBlock = 1 << 20;
  std::string block;
  for (std::uint64_t start = from; start + kJournalHeader <= size; start += kBlock) {
    // The block and, after it, the rest of a header that begins in it.
    const std::size_t n = static_cast<std::size_t>(
        std::min<std::uint64_t>(kBlock + kJournalHeader2 - 1, size - start));
    if (!file.Read(start, n, &block)) return size;
    for (std::size_t i = 0; i + kJournalHeader <= n && i < kBlock; ++i) {
      if (block[i] != 'I' || block[i + 1] != 'S' || block[i + 2] != 'J' ||
          (block[i + 3] != 'R' && block[i + 3] != '2')) {
        continue;
      }
      std::uint32_t crc = 0;
      if (ParseHeader(block.data() + i, std::min(kJournalHeader2, n - i), e, &crc) &&
          RecordChecks(prefix, size, start + i, block.data() + i, *e, crc)) {
        e->offset = start + i + e->header_len;
        return start + i;
      }
    }
  }
  return size;
}

}  // namespace

JournalScan ScanJournal(const fs::path& dir, bool truncate_torn) {
  JournalScan scan;
  const fs::path path = dir / "journal.bin";
  std::optional<PositionalFile> file(std::in_place, path);
  if (!file->ok()) return scan;
  scan.file_bytes = file->size();
  std::uint64_t p = 0;
  std::string header, payload;
  std::optional<PrefixCrc> prefix;  // from the first damage on
  while (p < scan.file_bytes) {
    JournalScan::Entry e;
    if (ValidRecordAt(*file, scan.file_bytes, p, &e, &header, &payload)) {
      scan.entries.push_back(e);
      p = e.offset + e.payload_len();
      continue;
    }
    // A damaged record: resynchronise on the next valid one, whose own CRC vouches for it.
    // None after it: a torn tail (a kill during a write).
    if (!prefix) prefix.emplace(*file, scan.file_bytes, p + 1);
    const std::uint64_t next = NextValidRecord(*file, scan.file_bytes, p + 1, &*prefix, &e);
    if (next == scan.file_bytes) break;
    JournalScan::Damage d;
    d.offset = p;
    d.bytes = next - p;
    JournalScan::Entry claimed;
    std::uint32_t crc = 0;
    const std::size_t available =
        static_cast<std::size_t>(std::min<std::uint64_t>(kJournalHeader2, next - p));
    if (available >= kJournalHeader && file->Read(p, available, &header) &&
        ParseHeader(header.data(), available, &claimed, &crc) &&
        claimed.header_len + claimed.payload_len() == d.bytes) {
      d.records = 1;  // an intact header whose length ends exactly at the next record
      d.run_id = claimed.run_id;
    }
    scan.damaged.push_back(d);
    p = next;
  }
  scan.valid_bytes = p;
  scan.torn_tail = p != scan.file_bytes;
  if (!truncate_torn || (!scan.torn_tail && scan.damaged.empty())) return scan;
  if (!scan.damaged.empty()) {
    // The journal again without its damaged records (temporary file, fsync, rename), so that
    // what is appended next follows valid records only.
    {
      AtomicFile repaired(path);
      std::string record;
      for (const JournalScan::Entry& e : scan.entries) {
        const std::uint64_t start = e.offset - e.header_len;
        if (!file->Read(start, static_cast<std::size_t>(e.header_len + e.payload_len()),
                        &record)) {
          throw std::runtime_error("cannot read " + path.string() + " to repair it");
        }
        repaired.Write(record);
      }
      file.reset();
      repaired.Commit();
    }
    JournalScan clean = ScanJournal(dir, false);
    clean.damaged = std::move(scan.damaged);
    clean.torn_tail = scan.torn_tail;
    clean.repaired = true;
    return clean;
  }
  if (::truncate(path.c_str(), static_cast<off_t>(p)) != 0) {
    throw std::runtime_error("cannot truncate the torn tail of " + path.string() + ": " +
                             std::strerror(errno));
  }
  scan.repaired = true;
  return scan;
}

}  // namespace icestab
