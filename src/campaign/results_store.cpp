// SPDX-License-Identifier: GPL-3.0-or-later
#include "icestab/campaign/results_store.hpp"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstring>
#include <ctime>
#include <fstream>
#include <numbers>
#include <sstream>
#include <stdexcept>
#include <utility>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include "icestab/campaign/scenario_run.hpp"
#include "icestab/common/text.hpp"
#include "icestab/sim/an_ndi_loop.hpp"
#include "icestab/version.hpp"

namespace icestab {
namespace {

namespace fs = std::filesystem;
constexpr std::uint32_t kJournalMagic = 0x524A5349;  // "ISJR"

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

template <typename T>
void Put(std::string* s, T v) {
  s->append(reinterpret_cast<const char*>(&v), sizeof v);
}
template <typename T>
T Get(const char* p) {
  T v;
  std::memcpy(&v, p, sizeof v);
  return v;
}

std::string CsvQuote(const std::string& s) {
  std::string out = "\"";
  for (const char ch : s) {
    if (ch == '"') out += '"';
    out += ch == '\n' ? ' ' : ch;
  }
  return out + "\"";
}

// Splits one CSV line (quoted fields with "" escapes).
std::vector<std::string> SplitCsv(const std::string& line) {
  std::vector<std::string> cells(1);
  bool quoted = false;
  for (std::size_t i = 0; i < line.size(); ++i) {
    const char ch = line[i];
    if (quoted) {
      if (ch == '"' && i + 1 < line.size() && line[i + 1] == '"') {
        cells.back() += '"';
        ++i;
      } else if (ch == '"') {
        quoted = false;
      } else {
        cells.back() += ch;
      }
    } else if (ch == '"') {
      quoted = true;
    } else if (ch == ',') {
      cells.emplace_back();
    } else {
      cells.back() += ch;
    }
  }
  return cells;
}

double ToDouble(const std::string& s) {
  if (s == "nan") return std::numeric_limits<double>::quiet_NaN();
  if (s == "inf") return std::numeric_limits<double>::infinity();
  if (s == "-inf") return -std::numeric_limits<double>::infinity();
  return std::strtod(s.c_str(), nullptr);
}

void WriteAll(int fd, const char* data, std::size_t n, const fs::path& path) {
  std::size_t done = 0;
  while (done < n) {
    const ssize_t w = ::write(fd, data + done, n - done);
    if (w < 0) {
      if (errno == EINTR) continue;
      throw std::runtime_error("cannot write " + path.string() + ": " + std::strerror(errno) +
                               (errno == ENOSPC ? " (disk full)" : ""));
    }
    done += static_cast<std::size_t>(w);
  }
}

std::string ReadFile(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

}  // namespace

std::string UtcNow() {
  const std::time_t now = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&now, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

void EncodeFrozen(const std::vector<FrozenRecord>& frozen, FrozenRecording mode,
                  std::string* out) {
  if (mode == FrozenRecording::kNone) return;
  const bool eig = mode == FrozenRecording::kAll;
  out->reserve(frozen.size() * (eig ? 152 : 48));
  for (const FrozenRecord& r : frozen) {
    const LoopDesign& d = r.design;
    Put<double>(out, r.t);
    Put<std::uint8_t>(out, static_cast<std::uint8_t>(r.loop));
    Put<std::uint8_t>(out, static_cast<std::uint8_t>(d.care_status));
    Put<std::uint8_t>(out, static_cast<std::uint8_t>(d.care_path));
    Put<std::uint8_t>(out, static_cast<std::uint8_t>(eig ? d.eig_plant.size() : 0));
    Put<std::uint8_t>(out, static_cast<std::uint8_t>(eig ? d.eig_closed.size() : 0));
    Put<std::uint8_t>(out, 0);
    Put<std::uint16_t>(out, 0);
    Put<double>(out, d.lambda);
    Put<double>(out, d.closed_abscissa);
    Put<double>(out, d.certificate_margin);
    Put<double>(out, d.care_residual);
    if (!eig) continue;
    for (const LoopEigenvalues* e : {&d.eig_plant, &d.eig_closed}) {
      for (int i = 0; i < e->size(); ++i) {
        Put<float>(out, static_cast<float>((*e)[i].real()));
        Put<float>(out, static_cast<float>((*e)[i].imag()));
      }
    }
  }
}

std::string RunsCsvHeader() {
  return "run_id,ic_index,variant,kappa,steps,dh_m,du_mps,dalpha_or_dw,dq_rad_s,dtheta_rad,"
         "status,message,cost_J,cost_lqr,lambda_min,lambda_max,max_cl_abscissa,"
         "min_certificate_margin,max_abs_h_err_m,max_abs_u_err_mps,settling_time_s,"
         "saturated_steps,n_redesigns,controller,iae_h,iae_u,effort_e,effort_t,"
         "q_sign_changes,tv_delta_e,tv_delta_t,max_alpha_dev_deg,max_weight_norm,"
         "max_coupled_abscissa\n";
}

std::string FormatRunRow(const RunRow& r) {
  std::string s = std::to_string(r.run_id) + "," + std::to_string(r.ic_index) + "," +
                  CsvQuote(r.variant) + ",";
  AppendExact(r.kappa, &s);
  s += "," + std::to_string(r.steps);
  for (double d : r.delta) {
    s += ',';
    AppendExact(d, &s);
  }
  s += "," + r.status + "," + CsvQuote(r.message);
  for (double v : {r.cost_J, r.cost_lqr, r.lambda_min, r.lambda_max, r.max_cl_abscissa,
                   r.min_certificate_margin, r.max_abs_h_err_m, r.max_abs_u_err_mps,
                   r.settling_time_s}) {
    s += ',';
    AppendExact(v, &s);
  }
  s += "," + std::to_string(r.saturated_steps) + "," + std::to_string(r.n_redesigns) + "," +
       r.controller;
  const ComparisonMetrics& m = r.metrics;
  for (double v : {m.iae_h, m.iae_u, m.effort_e, m.effort_t}) {
    s += ',';
    AppendExact(v, &s);
  }
  s += "," + std::to_string(m.q_sign_changes);
  for (double v : {m.tv_e, m.tv_t, m.max_alpha_dev_deg, r.max_weight_norm,
                   r.max_coupled_abscissa}) {
    s += ',';
    AppendExact(v, &s);
  }
  s += '\n';
  return s;
}

bool ParseRunRow(const std::string& line, RunRow* r) {
  const std::vector<std::string> c = SplitCsv(line);
  if (c.size() != 34) return false;
  r->run_id = std::stoll(c[0]);
  r->ic_index = std::stoi(c[1]);
  r->variant = c[2];
  r->kappa = ToDouble(c[3]);
  r->steps = std::stoi(c[4]);
  for (int k = 0; k < kNumIcDims; ++k) r->delta[k] = ToDouble(c[5 + k]);
  r->status = c[10];
  r->message = c[11];
  double* v[] = {&r->cost_J, &r->cost_lqr, &r->lambda_min, &r->lambda_max, &r->max_cl_abscissa,
                 &r->min_certificate_margin, &r->max_abs_h_err_m, &r->max_abs_u_err_mps,
                 &r->settling_time_s};
  for (int k = 0; k < 9; ++k) *v[k] = ToDouble(c[12 + k]);
  r->saturated_steps = std::stoi(c[21]);
  r->n_redesigns = std::stoi(c[22]);
  r->controller = c[23];
  ComparisonMetrics& m = r->metrics;
  m.iae_h = ToDouble(c[24]);
  m.iae_u = ToDouble(c[25]);
  m.effort_e = ToDouble(c[26]);
  m.effort_t = ToDouble(c[27]);
  m.q_sign_changes = std::stoi(c[28]);
  m.tv_e = ToDouble(c[29]);
  m.tv_t = ToDouble(c[30]);
  m.max_alpha_dev_deg = ToDouble(c[31]);
  r->max_weight_norm = ToDouble(c[32]);
  r->max_coupled_abscissa = ToDouble(c[33]);
  return true;
}

std::vector<FrozenEntry> DecodeFrozen(const std::string& blob) {
  std::vector<FrozenEntry> out;
  std::size_t p = 0;
  while (p + 48 <= blob.size()) {
    FrozenEntry e;
    const char* b = blob.data() + p;
    e.t = Get<double>(b);
    e.loop = Get<std::uint8_t>(b + 8);
    e.care_status = Get<std::uint8_t>(b + 9);
    e.care_path = Get<std::uint8_t>(b + 10);
    const int n_plant = Get<std::uint8_t>(b + 11);
    const int n_closed = Get<std::uint8_t>(b + 12);
    e.lambda = Get<double>(b + 16);
    e.closed_abscissa = Get<double>(b + 24);
    e.certificate_margin = Get<double>(b + 32);
    e.care_residual = Get<double>(b + 40);
    p += 48;
    for (auto [n, v] : {std::pair{n_plant, &e.eig_plant}, std::pair{n_closed, &e.eig_closed}}) {
      for (int i = 0; i < n; ++i, p += 8) {
        v->emplace_back(Get<float>(blob.data() + p), Get<float>(blob.data() + p + 4));
      }
    }
    out.push_back(std::move(e));
  }
  return out;
}

// ---------------------------------------------------------------- journal
//
// Record: u32 magic, i64 run_id, u32 row_len, u32 timing_len, u32 frozen_len, u32 crc, then
// the payload row ‖ timing ‖ frozen; crc = CRC-32 of the 20 header bytes before it and the
// payload.

JournalWriter::JournalWriter(const fs::path& dir) : path_(dir / "journal.bin") {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) throw std::runtime_error("cannot create " + dir.string() + ": " + ec.message());
  fd_ = ::open(path_.c_str(), O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0644);
  if (fd_ < 0) {
    throw std::runtime_error("cannot open " + path_.string() + " for writing: " +
                             std::strerror(errno));
  }
}

JournalWriter::~JournalWriter() {
  if (fd_ >= 0) {
    ::fsync(fd_);
    ::close(fd_);
  }
}

void JournalWriter::Append(const RunOutput& out) {
  std::string timing;
  AppendExact(out.wall_s, &timing);
  const std::string row = FormatRunRow(out.row);
  buffer_.clear();
  Put<std::uint32_t>(&buffer_, kJournalMagic);
  Put<std::int64_t>(&buffer_, out.row.run_id);
  Put<std::uint32_t>(&buffer_, static_cast<std::uint32_t>(row.size()));
  Put<std::uint32_t>(&buffer_, static_cast<std::uint32_t>(timing.size()));
  Put<std::uint32_t>(&buffer_, static_cast<std::uint32_t>(out.frozen_blob.size()));
  std::string payload = row + timing + out.frozen_blob;
  std::uint32_t crc = Crc32(buffer_.data(), buffer_.size());
  crc = Crc32((std::string(reinterpret_cast<const char*>(&crc), 4) + payload).data(),
              4 + payload.size());
  Put<std::uint32_t>(&buffer_, crc);
  buffer_ += payload;
  WriteAll(fd_, buffer_.data(), buffer_.size(), path_);
}

void JournalWriter::Sync() {
  if (::fsync(fd_) != 0) {
    throw std::runtime_error("cannot flush " + path_.string() + ": " + std::strerror(errno));
  }
}

namespace {

// Positional reads of a file, without loading it.
class FileReader {
 public:
  explicit FileReader(const fs::path& p) : fd_(::open(p.c_str(), O_RDONLY | O_CLOEXEC)) {}
  ~FileReader() {
    if (fd_ >= 0) ::close(fd_);
  }
  bool ok() const { return fd_ >= 0; }
  std::uint64_t size() const {
    struct stat st{};
    return fd_ >= 0 && ::fstat(fd_, &st) == 0 ? static_cast<std::uint64_t>(st.st_size) : 0;
  }
  // Reads n bytes at offset into *out; false if short.
  bool Read(std::uint64_t offset, std::size_t n, std::string* out) const {
    out->resize(n);
    std::size_t done = 0;
    while (done < n) {
      const ssize_t r = ::pread(fd_, out->data() + done, n - done,
                                static_cast<off_t>(offset + done));
      if (r < 0 && errno == EINTR) continue;
      if (r <= 0) return false;
      done += static_cast<std::size_t>(r);
    }
    return true;
  }

 private:
  int fd_;
};

// A file written through a temporary name, then fsync'ed and renamed over the target.
class AtomicFile {
 public:
  explicit AtomicFile(const fs::path& p) : path_(p), tmp_(p.string() + ".tmp") {
    fd_ = ::open(tmp_.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
    if (fd_ < 0) throw std::runtime_error("cannot write " + tmp_.string() + ": " + std::strerror(errno));
  }
  ~AtomicFile() {
    if (fd_ >= 0) {
      ::close(fd_);
      ::unlink(tmp_.c_str());
    }
  }
  void Write(std::string_view s) {
    buffer_ += s;
    if (buffer_.size() > (1u << 20)) Flush();
  }
  void Commit() {
    Flush();
    if (::fsync(fd_) != 0 || ::close(fd_) != 0) {
      fd_ = -1;
      throw std::runtime_error("cannot flush " + tmp_.string() + ": " + std::strerror(errno));
    }
    fd_ = -1;
    if (::rename(tmp_.c_str(), path_.c_str()) != 0) {
      throw std::runtime_error("cannot rename " + tmp_.string() + ": " + std::strerror(errno));
    }
  }

 private:
  void Flush() {
    WriteAll(fd_, buffer_.data(), buffer_.size(), tmp_);
    buffer_.clear();
  }
  fs::path path_, tmp_;
  int fd_ = -1;
  std::string buffer_;
};

constexpr std::size_t kJournalHeader = 4 + 8 + 4 + 4 + 4 + 4;

}  // namespace

JournalScan ScanJournal(const fs::path& dir, bool truncate_torn) {
  JournalScan scan;
  const fs::path path = dir / "journal.bin";
  const FileReader file(path);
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

// ---------------------------------------------------------------- canonical files

void WriteManifest(const fs::path& dir, const Campaign& c, const StoreCounts& counts,
                   const std::string& started_utc, const std::string& finished_utc) {
  std::string j = "{\n";
  auto field = [&j](const char* k, const std::string& v, bool last = false) {
    j += "  " + JsonQuote(k) + ": " + v + (last ? "\n" : ",\n");
  };
  field("format", JsonQuote("icestab-results-1"));
  field("campaign_name", JsonQuote(c.name));
  field("campaign_file", JsonQuote(c.path.string()));
  char hash[32];
  std::snprintf(hash, sizeof hash, "%016llx", static_cast<unsigned long long>(c.hash));
  field("campaign_fnv1a64", JsonQuote(hash));
  field("icestab_version", JsonQuote(kVersion));
  field("git_commit", JsonQuote(kGitCommit));
  field("seed", std::to_string(c.seed));
  field("started_utc", JsonQuote(started_utc));
  field("finished_utc", JsonQuote(finished_utc));
  field("complete", counts.done == counts.total ? "true" : "false");
  field("runs_total", std::to_string(counts.total));
  field("runs_done", std::to_string(counts.done));
  std::string statuses = "{";
  bool first = true;
  for (const auto& [k, v] : counts.status_counts) {
    statuses += (first ? "" : ", ") + JsonQuote(k) + ": " + std::to_string(v);
    first = false;
  }
  field("status_counts", statuses + "}");
  std::string variants = "[";
  for (std::size_t v = 0; v < c.variants.size(); ++v) {
    const CampaignVariant& cv = c.variants[v];
    std::string kappas = "[", steps = "[";
    for (std::size_t k = 0; k < cv.kappas.size(); ++k) kappas += (k ? ", " : "") + JsonNumber(cv.kappas[k]);
    for (std::size_t k = 0; k < cv.steps.size(); ++k) steps += (k ? ", " : "") + std::to_string(cv.steps[k]);
    const Scenario& sc = cv.scenario;
    std::string resolved =
        ", \"aircraft\": " + JsonQuote(sc.aircraft_path.string()) +
        ", \"trim_altitude_m\": " + JsonNumber(sc.trim.altitude_m) +
        ", \"trim_airspeed_mps\": " + JsonNumber(sc.trim.airspeed_mps) +
        ", \"dt_s\": " + JsonNumber(sc.simulation.dt_s) +
        ", \"t_end_s\": " + JsonNumber(sc.simulation.t_end_s) +
        ", \"icing_configuration\": " + JsonQuote(ToString(sc.icing.configuration)) +
        ", \"icing_law\": " + JsonQuote(ToString(sc.icing.law)) +
        ", \"icing_t1_s\": " + JsonNumber(sc.icing.start_s) +
        ", \"icing_duration_s\": " + JsonNumber(sc.icing.duration_s);
    if (sc.controller == "ars_lqr") {
      std::string q = "[", r = "[";
      for (std::size_t k = 0; k < sc.ars_lqr.weights.q.size(); ++k) {
        q += (k ? ", " : "") + JsonNumber(sc.ars_lqr.weights.q[k]);
      }
      for (std::size_t k = 0; k < sc.ars_lqr.weights.r.size(); ++k) {
        r += (k ? ", " : "") + JsonNumber(sc.ars_lqr.weights.r[k]);
      }
      resolved += ", \"structure\": " + JsonQuote(ToString(sc.ars_lqr.structure)) +
                  ", \"weights\": " + JsonQuote(sc.weights_preset) + ", \"Q\": " + q +
                  "], \"R\": " + r + "], \"lambda_mode\": " +
                  JsonQuote(ToString(sc.ars_lqr.lambda.mode)) +
                  ", \"lambda_gain\": " + JsonNumber(sc.ars_lqr.lambda.gain) +
                  ", \"lambda_floor\": " + JsonNumber(sc.ars_lqr.lambda.floor) +
                  ", \"control_update\": " + JsonQuote(ToString(sc.closed_loop.update)) +
                  ", \"h_ref_m\": " + JsonNumber(sc.closed_loop.h_ref_m) +
                  ", \"u_ref_mps\": " + JsonNumber(sc.closed_loop.u_ref_mps);
    }
    variants += std::string(v ? ", " : "") + "{\"name\": " + JsonQuote(cv.scenario.name) +
                ", \"controller\": " + JsonQuote(cv.scenario.controller) + resolved +
                ", \"first_run_id\": " + std::to_string(c.variant_offsets[v]) +
                ", \"kappas\": " + kappas + "], \"steps\": " + steps + "]}";
  }
  field("variants", variants + "]");
  field("initial_conditions", std::to_string(c.initial_conditions.count));
  field("campaign_text", JsonQuote(c.text), true);
  j += "}\n";
  WriteFileAtomic(dir / "manifest.json", j);
}

StoreCounts FinalizeStore(const fs::path& dir, const Campaign& c, const std::string& started_utc,
                          const std::string& finished_utc) {
  JournalScan scan = ScanJournal(dir, false);
  std::sort(scan.entries.begin(), scan.entries.end(),
            [](const JournalScan::Entry& a, const JournalScan::Entry& b) {
              return a.run_id < b.run_id;
            });
  // A run journaled twice keeps one copy: runs are deterministic, so the copies are identical.
  scan.entries.erase(std::unique(scan.entries.begin(), scan.entries.end(),
                                 [](const JournalScan::Entry& a, const JournalScan::Entry& b) {
                                   return a.run_id == b.run_id;
                                 }),
                     scan.entries.end());
  const FileReader journal(dir / "journal.bin");
  AtomicFile runs(dir / "runs.csv"), timings(dir / "timings.csv"), frozen(dir / "frozen.bin"),
      index(dir / "frozen.idx");
  runs.Write(RunsCsvHeader());
  timings.Write("run_id,wall_s\n");
  index.Write("run_id,offset,bytes\n");
  StoreCounts counts;
  counts.total = c.run_count;
  std::uint64_t frozen_offset = 0;
  std::string payload;
  for (const JournalScan::Entry& e : scan.entries) {
    const std::size_t n = static_cast<std::size_t>(e.row_len) + e.timing_len + e.frozen_len;
    if (!journal.Read(e.offset, n, &payload)) {
      throw std::runtime_error("cannot read " + (dir / "journal.bin").string());
    }
    const std::string_view row(payload.data(), e.row_len);
    runs.Write(row);
    timings.Write(std::to_string(e.run_id) + "," +
                  std::string(payload.data() + e.row_len, e.timing_len) + "\n");
    if (e.frozen_len > 0) {
      index.Write(std::to_string(e.run_id) + "," + std::to_string(frozen_offset) + "," +
                  std::to_string(e.frozen_len) + "\n");
      frozen.Write(std::string_view(payload.data() + e.row_len + e.timing_len, e.frozen_len));
      frozen_offset += e.frozen_len;
    }
    RunRow r;
    if (ParseRunRow(std::string(row.substr(0, row.size() - 1)), &r)) ++counts.status_counts[r.status];
    ++counts.done;
  }
  runs.Commit();
  timings.Commit();
  frozen.Commit();
  index.Commit();
  WriteManifest(dir, c, counts, started_utc, finished_utc);
  return counts;
}

// ---------------------------------------------------------------- reader

ResultsReader::ResultsReader(const fs::path& dir) : dir_(dir) {
  const std::string manifest = ReadFile(dir / "manifest.json");
  if (manifest.empty()) {
    throw std::runtime_error(dir.string() + " is not an icestab results directory (no "
                             "manifest.json)");
  }
  auto value = [&manifest](const std::string& key) {
    const std::size_t p = manifest.find("\"" + key + "\": ");
    if (p == std::string::npos) return std::string();
    const std::size_t b = p + key.size() + 4;
    const std::size_t e = manifest.find_first_of(",\n", b);
    return manifest.substr(b, e - b);
  };
  total_ = std::stoll(value("runs_total"));
  complete_ = value("complete") == "true";
  std::string h = value("campaign_fnv1a64");
  if (h.size() >= 2) hash_ = std::stoull(h.substr(1, h.size() - 2), nullptr, 16);
  std::ifstream in(dir / "runs.csv");
  std::string line;
  std::getline(in, line);
  while (std::getline(in, line)) {
    RunRow r;
    if (!ParseRunRow(line, &r)) {
      throw std::runtime_error((dir / "runs.csv").string() + ": malformed row: " + line);
    }
    runs_.push_back(std::move(r));
  }
  std::ifstream idx(dir / "frozen.idx");
  std::getline(idx, line);
  while (std::getline(idx, line)) {
    std::stringstream ss(line);
    std::string a, b, c;
    std::getline(ss, a, ',');
    std::getline(ss, b, ',');
    std::getline(ss, c, ',');
    frozen_index_[std::stoll(a)] = {std::stoull(b), std::stoull(c)};
  }
}

std::vector<FrozenEntry> ResultsReader::Frozen(std::int64_t run_id) const {
  const auto it = frozen_index_.find(run_id);
  if (it == frozen_index_.end()) return {};
  std::ifstream in(dir_ / "frozen.bin", std::ios::binary);
  in.seekg(static_cast<std::streamoff>(it->second.first));
  std::string blob(it->second.second, '\0');
  in.read(blob.data(), static_cast<std::streamsize>(blob.size()));
  return DecodeFrozen(blob);
}

}  // namespace icestab
