// SPDX-License-Identifier: GPL-3.0-or-later
#include "icestab/export/hdf5_export.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <limits>
#include <new>
#include <optional>
#include <set>
#include <stdexcept>
#include <string>
#include <string_view>
#include <system_error>
#include <utility>
#include <vector>

#include <hdf5.h>
#include <nlohmann/json.hpp>

#include "icestab/campaign/manifest.hpp"
#include "icestab/campaign/results_reader.hpp"
#include "icestab/campaign/run_row.hpp"
#include "icestab/common/csv.hpp"
#include "icestab/common/io.hpp"
#include "icestab/control/margins.hpp"
#include "icestab/version.hpp"

namespace icestab {
namespace {

namespace fs = std::filesystem;
using Json = nlohmann::ordered_json;

constexpr const char* kExportFormat = "icestab-hdf5-1";
constexpr std::size_t kChunkBytes = std::size_t{1} << 20;  // about 1 MiB per chunk
constexpr unsigned kDeflateLevel = 4;                      // zlib: most of level 9's gain
constexpr std::size_t kBatchRows = 8192;                   // rows formatted and written at once
constexpr float kPad = std::numeric_limits<float>::quiet_NaN();

// runs.csv's text and integer columns (RunRow's std::string and int/int64 fields); every
// other column is a double. A column added to RunRow later is a double unless listed here (a
// text cell in it fails the export with the column's name, and the export test).
const std::set<std::string, std::less<>> kTextColumns = {"variant", "status", "message",
                                                         "controller", "ltv_certified",
                                                         "optimal_status"};
const std::set<std::string, std::less<>> kIntegerColumns = {
    "run_id", "ic_index", "steps", "saturated_steps", "n_redesigns", "q_sign_changes"};

// ---- HDF5 plumbing --------------------------------------------------------------------------

// The description of the innermost error on HDF5's stack (where it was detected), and the
// stack cleared.
herr_t TakeInnermost(unsigned n, const H5E_error2_t* e, void* data) {
  if (n == 0 && e->desc != nullptr) *static_cast<std::string*>(data) = e->desc;
  return 0;
}

std::string TakeHdf5Reason() {
  std::string reason;
  H5Ewalk2(H5E_DEFAULT, H5E_WALK_UPWARD, TakeInnermost, &reason);
  H5Eclear2(H5E_DEFAULT);
  return reason.empty() ? "no reason given by HDF5" : reason;
}

// Where HDF5 calls fail: the file as the user named it.
struct Target {
  fs::path out;
  [[noreturn]] void Fail(const std::string& what) const {
    throw std::runtime_error("cannot write " + out.string() + ": " + what + " failed (" +
                             TakeHdf5Reason() + ")");
  }
  hid_t Check(hid_t id, const std::string& what) const {
    if (id < 0) Fail(what);
    return id;
  }
  void Check(herr_t status, const std::string& what) const {
    if (status < 0) Fail(what);
  }
};

// An HDF5 identifier, closed when destroyed. Move-only.
class Id {
 public:
  using Closer = herr_t (*)(hid_t);
  Id(hid_t id, Closer close) : id_(id), close_(close) {}
  Id(Id&& other) noexcept : id_(std::exchange(other.id_, -1)), close_(other.close_) {}
  Id(const Id&) = delete;
  Id& operator=(const Id&) = delete;
  Id& operator=(Id&&) = delete;
  ~Id() {
    if (id_ >= 0) close_(id_);
  }
  hid_t get() const { return id_; }
  /// Closes now; the status of the close.
  herr_t Close() { return id_ >= 0 ? close_(std::exchange(id_, -1)) : 0; }

 private:
  hid_t id_;
  Closer close_;
};

Id Type(const Target& t, hid_t id, const char* what) { return Id(t.Check(id, what), H5Tclose); }
Id Space(const Target& t, hid_t id) { return Id(t.Check(id, "H5Screate"), H5Sclose); }

// A variable-length UTF-8 string type.
Id StringType(const Target& t) {
  Id s = Type(t, H5Tcopy(H5T_C_S1), "H5Tcopy");
  t.Check(H5Tset_size(s.get(), H5T_VARIABLE), "H5Tset_size");
  t.Check(H5Tset_cset(s.get(), H5T_CSET_UTF8), "H5Tset_cset");
  return s;
}

// ---- Compound rows --------------------------------------------------------------------------

// A table row built member by member: in memory native types at aligned offsets, in the file
// the same members packed, as little-endian IEEE floats and two's-complement integers.
class RowLayout {
 public:
  enum class Kind { kInt64, kInt32, kUInt8, kFloat64, kFloat32Array, kString };

  /// Adds a member; returns its offset in a memory row. `width` is the array length.
  std::size_t Add(std::string name, Kind kind, int width = 1) {
    const std::size_t size = MemorySize(kind, width);
    const std::size_t align = kind == Kind::kFloat32Array ? alignof(float) : std::min<std::size_t>(size, 8);
    size_ = (size_ + align - 1) / align * align;
    members_.push_back({std::move(name), kind, width, size_});
    size_ += size;
    return members_.back().offset;
  }
  /// Bytes per row in memory (a multiple of 8).
  std::size_t size() const { return (size_ + 7) / 8 * 8; }

  Id MemoryType(const Target& t) const { return Build(t, false); }
  Id FileType(const Target& t) const { return Build(t, true); }

 private:
  struct Member {
    std::string name;
    Kind kind;
    int width;
    std::size_t offset;
  };
  static std::size_t MemorySize(Kind kind, int width) {
    switch (kind) {
      case Kind::kInt64: return 8;
      case Kind::kInt32: return 4;
      case Kind::kUInt8: return 1;
      case Kind::kFloat64: return 8;
      case Kind::kFloat32Array: return 4 * static_cast<std::size_t>(width);
      case Kind::kString: return sizeof(const char*);
    }
    return 0;
  }
  Id MemberType(const Target& t, const Member& m, bool file) const {
    switch (m.kind) {
      case Kind::kInt64: return Type(t, H5Tcopy(file ? H5T_STD_I64LE : H5T_NATIVE_INT64), "H5Tcopy");
      case Kind::kInt32: return Type(t, H5Tcopy(file ? H5T_STD_I32LE : H5T_NATIVE_INT32), "H5Tcopy");
      case Kind::kUInt8: return Type(t, H5Tcopy(file ? H5T_STD_U8LE : H5T_NATIVE_UINT8), "H5Tcopy");
      case Kind::kFloat64: return Type(t, H5Tcopy(file ? H5T_IEEE_F64LE : H5T_NATIVE_DOUBLE), "H5Tcopy");
      case Kind::kFloat32Array: {
        const hsize_t dim = static_cast<hsize_t>(m.width);
        return Type(t, H5Tarray_create2(file ? H5T_IEEE_F32LE : H5T_NATIVE_FLOAT, 1, &dim),
                    "H5Tarray_create2");
      }
      case Kind::kString: return StringType(t);
    }
    return Id(-1, H5Tclose);
  }
  Id Build(const Target& t, bool file) const {
    std::vector<Id> types;
    std::size_t packed = 0;
    for (const Member& m : members_) {
      types.push_back(MemberType(t, m, file));
      packed += H5Tget_size(types.back().get());
    }
    Id compound = Type(t, H5Tcreate(H5T_COMPOUND, file ? packed : size()), "H5Tcreate");
    std::size_t offset = 0;
    for (std::size_t i = 0; i < members_.size(); ++i) {
      const std::size_t at = file ? offset : members_[i].offset;
      t.Check(H5Tinsert(compound.get(), members_[i].name.c_str(), at, types[i].get()),
              "H5Tinsert " + members_[i].name);
      offset += H5Tget_size(types[i].get());
    }
    return compound;
  }

  std::vector<Member> members_;
  std::size_t size_ = 0;
};

template <typename T>
void Put(std::vector<unsigned char>* buf, std::size_t at, T v) {
  std::memcpy(buf->data() + at, &v, sizeof v);
}

// A one-dimensional dataset of compound rows written in order, batch by batch: chunked with
// the shuffle and deflate filters (both built into every HDF5 library: h5py and MATLAB read
// them) when it has rows.
class TableWriter {
 public:
  TableWriter(const Target& t, hid_t file, const char* name, const RowLayout& layout,
              hsize_t rows)
      : t_(t), rows_(rows), mem_type_(layout.MemoryType(t)),
        dataset_(Create(t, file, name, layout, rows)) {}
  /// Writes the next n rows (n × layout.size() bytes of `rows`).
  void Write(const std::vector<unsigned char>& rows, hsize_t n) {
    if (n == 0) return;
    if (next_ + n > rows_) throw std::logic_error("TableWriter: more rows than the dataset has");
    const Id file_space = Space(t_, H5Dget_space(dataset_.get()));
    t_.Check(H5Sselect_hyperslab(file_space.get(), H5S_SELECT_SET, &next_, nullptr, &n, nullptr),
             "H5Sselect_hyperslab");
    const Id mem_space = Space(t_, H5Screate_simple(1, &n, nullptr));
    t_.Check(H5Dwrite(dataset_.get(), mem_type_.get(), mem_space.get(), file_space.get(),
                      H5P_DEFAULT, rows.data()),
             "H5Dwrite");
    next_ += n;
  }
  hid_t dataset() const { return dataset_.get(); }
  /// Closes the dataset; every row must have been written.
  void Close() {
    if (next_ != rows_) throw std::logic_error("TableWriter: rows left unwritten");
    t_.Check(dataset_.Close(), "H5Dclose");
  }

 private:
  static Id Create(const Target& t, hid_t file, const char* name, const RowLayout& layout,
                   hsize_t rows) {
    const Id file_type = layout.FileType(t);
    const Id space = Space(t, H5Screate_simple(1, &rows, nullptr));
    const Id dcpl(t.Check(H5Pcreate(H5P_DATASET_CREATE), "H5Pcreate"), H5Pclose);
    // No creation and modification times in the file: two exports of a store are the same bytes.
    t.Check(H5Pset_obj_track_times(dcpl.get(), false), "H5Pset_obj_track_times");
    if (rows > 0) {
      const hsize_t chunk =
          std::clamp<hsize_t>(kChunkBytes / H5Tget_size(file_type.get()), 1, rows);
      t.Check(H5Pset_chunk(dcpl.get(), 1, &chunk), "H5Pset_chunk");
      t.Check(H5Pset_shuffle(dcpl.get()), "H5Pset_shuffle");
      t.Check(H5Pset_deflate(dcpl.get(), kDeflateLevel), "H5Pset_deflate");
    }
    return Id(t.Check(H5Dcreate2(file, name, file_type.get(), space.get(), H5P_DEFAULT,
                                 dcpl.get(), H5P_DEFAULT),
                      std::string("H5Dcreate2 /") + name),
              H5Dclose);
  }

  const Target& t_;
  hsize_t rows_;
  hsize_t next_ = 0;
  Id mem_type_;
  Id dataset_;
};

// ---- Attributes -----------------------------------------------------------------------------

class Attributes {
 public:
  Attributes(const Target& t, hid_t object) : t_(t), object_(object) {}

  void String(const std::string& name, const std::string& value) {
    const Id type = StringType(t_);
    const char* p = value.c_str();
    Write(name, type.get(), type.get(), Space(t_, H5Screate(H5S_SCALAR)), &p);
  }
  void Strings(const std::string& name, const std::vector<std::string>& values) {
    const Id type = StringType(t_);
    std::vector<const char*> p;
    for (const std::string& v : values) p.push_back(v.c_str());
    const hsize_t n = p.size();
    Write(name, type.get(), type.get(), Space(t_, H5Screate_simple(1, &n, nullptr)), p.data());
  }
  /// A scalar (`scalar`) or a one-dimensional array of numbers of type T.
  template <typename T>
  void Numbers(const std::string& name, const std::vector<T>& values, bool scalar) {
    hid_t file_type, mem_type;
    if constexpr (std::is_same_v<T, double>) {
      file_type = H5T_IEEE_F64LE, mem_type = H5T_NATIVE_DOUBLE;
    } else if constexpr (std::is_same_v<T, std::int64_t>) {
      file_type = H5T_STD_I64LE, mem_type = H5T_NATIVE_INT64;
    } else if constexpr (std::is_same_v<T, std::uint64_t>) {
      file_type = H5T_STD_U64LE, mem_type = H5T_NATIVE_UINT64;
    } else {
      static_assert(std::is_same_v<T, std::uint8_t>);
      file_type = H5T_STD_U8LE, mem_type = H5T_NATIVE_UINT8;
    }
    const hsize_t n = values.size();
    Write(name, file_type, mem_type,
          Space(t_, scalar ? H5Screate(H5S_SCALAR) : H5Screate_simple(1, &n, nullptr)),
          values.data());
  }
  int count() const { return count_; }

 private:
  void Write(const std::string& name, hid_t file_type, hid_t mem_type, const Id& space,
             const void* data) {
    const Id attr(t_.Check(H5Acreate2(object_, name.c_str(), file_type, space.get(), H5P_DEFAULT,
                                      H5P_DEFAULT),
                           "H5Acreate2 attribute '" + name + "'"),
                  H5Aclose);
    t_.Check(H5Awrite(attr.get(), mem_type, data), "H5Awrite attribute '" + name + "'");
    ++count_;
  }

  const Target& t_;
  hid_t object_;
  int count_ = 0;
};

// One JSON value as attributes named `name` (docs/results-format.md, "HDF5 export"): objects
// flattened with dotted names; strings as UTF-8 strings, booleans as uint8 0/1, integers as
// int64 (uint64 above its range), other numbers and null (manifest.json's non-finite numbers)
// as float64 (null: NaN); an array of strings, of booleans, or of numbers and nulls (at least
// one number) as one array attribute of that kind (float64 when any element is not an
// integer); any other array element by element as NAME.0, NAME.1, …; empty objects and
// arrays give no attribute (manifest_json holds them).
void Flatten(const Json& j, const std::string& name, Attributes* out) {
  auto scalar_number = [&](const Json& v) {
    if (v.is_number_float() || v.is_null()) {
      out->Numbers<double>(name, {v.is_null() ? std::numeric_limits<double>::quiet_NaN()
                                              : v.get<double>()},
                           true);
    } else if (v.is_number_unsigned() &&
               v.get<std::uint64_t>() > static_cast<std::uint64_t>(INT64_MAX)) {
      out->Numbers<std::uint64_t>(name, {v.get<std::uint64_t>()}, true);
    } else {
      out->Numbers<std::int64_t>(name, {v.get<std::int64_t>()}, true);
    }
  };
  if (j.is_object()) {
    for (const auto& [key, value] : j.items()) {
      Flatten(value, name.empty() ? key : name + "." + key, out);
    }
    return;
  }
  if (j.is_string()) return out->String(name, j.get<std::string>());
  if (j.is_boolean()) return out->Numbers<std::uint8_t>(name, {static_cast<std::uint8_t>(j.get<bool>() ? 1 : 0)}, true);
  if (j.is_number() || j.is_null()) return scalar_number(j);
  // An array.
  if (j.empty()) return;
  const auto all = [&j](auto&& pred) { return std::all_of(j.begin(), j.end(), pred); };
  if (all([](const Json& v) { return v.is_string(); })) {
    std::vector<std::string> v;
    for (const Json& e : j) v.push_back(e.get<std::string>());
    return out->Strings(name, v);
  }
  if (all([](const Json& v) { return v.is_boolean(); })) {
    std::vector<std::uint8_t> v;
    for (const Json& e : j) v.push_back(e.get<bool>() ? 1 : 0);
    return out->Numbers(name, v, false);
  }
  const bool numeric = all([](const Json& v) { return v.is_number() || v.is_null(); }) &&
                       std::any_of(j.begin(), j.end(), [](const Json& v) { return v.is_number(); });
  if (numeric) {
    const bool integers = all([](const Json& v) { return v.is_number_integer(); });
    const bool negative = std::any_of(j.begin(), j.end(), [](const Json& v) {
      return v.is_number_integer() && !v.is_number_unsigned() && v.get<std::int64_t>() < 0;
    });
    const bool beyond = std::any_of(j.begin(), j.end(), [](const Json& v) {
      return v.is_number_unsigned() && v.get<std::uint64_t>() > static_cast<std::uint64_t>(INT64_MAX);
    });
    if (integers && !beyond) {
      std::vector<std::int64_t> v;
      for (const Json& e : j) v.push_back(e.get<std::int64_t>());
      return out->Numbers(name, v, false);
    }
    if (integers && !negative) {
      std::vector<std::uint64_t> v;
      for (const Json& e : j) v.push_back(e.get<std::uint64_t>());
      return out->Numbers(name, v, false);
    }
    std::vector<double> v;
    for (const Json& e : j) {
      v.push_back(e.is_null() ? std::numeric_limits<double>::quiet_NaN() : e.get<double>());
    }
    return out->Numbers(name, v, false);
  }
  for (std::size_t i = 0; i < j.size(); ++i) Flatten(j[i], name + "." + std::to_string(i), out);
}

// ---- The store ------------------------------------------------------------------------------

[[noreturn]] void Refuse(const fs::path& dir, const std::string& why) {
  throw std::runtime_error("cannot export " + dir.string() + ": " + why + "; nothing written");
}

// The manifest's refusals: a shard, an incomplete campaign.
void CheckShardAndCompleteness(const fs::path& dir, const ManifestSummary& m) {
  if (m.shard.active()) {
    Refuse(dir, "it is shard " + m.shard.Name() + " of campaign " + HashHex(m.campaign_hash) +
                    " (manifest.json 'shard'): merge the shards first (icestab merge)");
  }
  if (!m.complete || m.runs_done != m.runs_total) {
    Refuse(dir, "the campaign is incomplete (manifest.json: complete " +
                    std::string(m.complete ? "true" : "false") + ", " +
                    std::to_string(m.runs_done) + " of " + std::to_string(m.runs_total) +
                    " runs done): finish it with icestab run --resume");
  }
}

// The store's checks beyond the reader's: one row per run id.
void CheckComplete(const fs::path& dir, const ResultsReader& reader, const ManifestSummary& m) {
  CheckShardAndCompleteness(dir, m);
  const std::vector<RunRow>& rows = reader.runs();
  if (rows.empty() && m.runs_total > 0 && !fs::exists(dir / "runs.csv")) {
    Refuse(dir, (dir / "runs.csv").string() + " is missing (manifest.json says " +
                    std::to_string(m.runs_total) + " runs)");
  }
  if (static_cast<std::int64_t>(rows.size()) != m.runs_total) {
    Refuse(dir, (dir / "runs.csv").string() + " has " + std::to_string(rows.size()) +
                    " rows, manifest.json says " + std::to_string(m.runs_total) + " runs");
  }
  for (std::size_t i = 0; i < rows.size(); ++i) {
    if (rows[i].run_id != static_cast<std::int64_t>(i)) {
      Refuse(dir, (dir / "runs.csv").string() + ": row " + std::to_string(i + 1) + " is run " +
                      std::to_string(rows[i].run_id) + ", expected run " + std::to_string(i) +
                      " (the rows must be the runs 0 … " + std::to_string(m.runs_total - 1) +
                      " once each, in order)");
    }
  }
}

std::int64_t WriteRuns(const Target& t, hid_t file, const fs::path& dir,
                       const std::vector<RunRow>& rows) {
  const std::string header = RunsCsvHeader();
  const CsvTable names(header, "runs.csv header");
  enum class Cell { kText, kInteger, kNumber };
  std::vector<Cell> cells;
  std::vector<std::size_t> offsets;
  RowLayout layout;
  for (const std::string& name : names.header()) {
    const Cell c = kTextColumns.contains(name)      ? Cell::kText
                   : kIntegerColumns.contains(name) ? Cell::kInteger
                                                    : Cell::kNumber;
    cells.push_back(c);
    offsets.push_back(layout.Add(name, c == Cell::kText      ? RowLayout::Kind::kString
                                       : c == Cell::kInteger ? RowLayout::Kind::kInt64
                                                             : RowLayout::Kind::kFloat64));
  }
  TableWriter table(t, file, "runs", layout, rows.size());
  std::vector<unsigned char> buf;
  for (std::size_t start = 0; start < rows.size(); start += kBatchRows) {
    const std::size_t n = std::min(kBatchRows, rows.size() - start);
    // The rows as runs.csv has them (FormatRunRow: numbers in shortest round-trip form, so
    // parsing them back gives the same doubles), cell by cell.
    std::string text = header;
    for (std::size_t i = 0; i < n; ++i) text += FormatRunRow(rows[start + i]);
    const CsvTable batch(text, (dir / "runs.csv").string());
    buf.assign(n * layout.size(), 0);
    for (std::size_t r = 0; r < n; ++r) {
      const std::size_t row = r * layout.size();
      for (std::size_t c = 0; c < cells.size(); ++c) {
        const std::size_t at = row + offsets[c];
        switch (cells[c]) {
          case Cell::kText: Put<const char*>(&buf, at, batch.records()[r][c].c_str()); break;
          case Cell::kInteger: Put<std::int64_t>(&buf, at, CsvInteger(batch, r, c)); break;
          case Cell::kNumber: Put<double>(&buf, at, CsvNumber(batch, r, c)); break;
        }
      }
    }
    table.Write(buf, n);
  }
  Attributes attrs(t, table.dataset());
  attrs.String("description", "one row per run, runs.csv's columns (docs/results-format.md)");
  table.Close();
  return static_cast<std::int64_t>(rows.size());
}

struct FrozenShape {
  std::int64_t rows = 0;
  int a = 1, cl = 1, tr = 1;  // eigenvalue slots of eig_A, eig_cl, eig_true (≥ 1)
};

FrozenShape MeasureFrozen(const ResultsReader& reader) {
  FrozenShape s;
  for (const RunRow& row : reader.runs()) {
    for (const FrozenEntry& e : reader.Frozen(row.run_id)) {
      ++s.rows;
      s.a = std::max(s.a, static_cast<int>(e.eig_plant.size()));
      s.cl = std::max(s.cl, static_cast<int>(e.eig_closed.size()));
      s.tr = std::max(s.tr, static_cast<int>(e.eig_true.size()));
    }
  }
  return s;
}

void WriteFrozen(const Target& t, hid_t file, const ResultsReader& reader,
                 const FrozenShape& shape) {
  using K = RowLayout::Kind;
  RowLayout layout;
  const std::size_t o_run = layout.Add("run_id", K::kInt64);
  const std::size_t o_t = layout.Add("t", K::kFloat64);
  const std::size_t o_loop = layout.Add("loop", K::kInt32);
  const std::size_t o_status = layout.Add("riccati_status", K::kInt32);
  const std::size_t o_path = layout.Add("riccati_path", K::kInt32);
  const std::size_t o_lambda = layout.Add("Lambda", K::kFloat64);
  const std::size_t o_abscissa = layout.Add("cl_abscissa", K::kFloat64);
  const std::size_t o_margin = layout.Add("certificate_margin", K::kFloat64);
  const std::size_t o_residual = layout.Add("riccati_rel_residual", K::kFloat64);
  struct Eig {
    std::size_t count, re, im;
    int width;
  };
  auto add_eig = [&layout](const std::string& name, int width) {
    Eig e{};
    e.count = layout.Add("n_eig_" + name, K::kInt32);
    e.re = layout.Add("eig_" + name + "_re", K::kFloat32Array, width);
    e.im = layout.Add("eig_" + name + "_im", K::kFloat32Array, width);
    e.width = width;
    return e;
  };
  const Eig eig_a = add_eig("A", shape.a);
  const Eig eig_cl = add_eig("cl", shape.cl);
  const std::size_t o_true = layout.Add("true_computed", K::kUInt8);
  const std::size_t o_true_abscissa = layout.Add("true_cl_abscissa", K::kFloat64);
  const std::size_t o_true_margin = layout.Add("true_certificate_margin", K::kFloat64);
  const Eig eig_true = add_eig("true", shape.tr);
  const std::size_t o_margins_status = layout.Add("margins_status", K::kInt32);
  std::vector<std::size_t> o_margins;
  LoopMargins probe;
  VisitRecordedMargins(probe, [&](const char* name, double&) {
    o_margins.push_back(layout.Add(name, K::kFloat64));
  });

  TableWriter table(t, file, "frozen", layout, static_cast<hsize_t>(shape.rows));
  std::vector<unsigned char> buf;
  buf.reserve(kBatchRows * layout.size());
  auto put_eig = [&buf](std::size_t row, const Eig& e,
                        const std::vector<std::complex<float>>& v) {
    Put<std::int32_t>(&buf, row + e.count, static_cast<std::int32_t>(v.size()));
    for (int k = 0; k < e.width; ++k) {
      const bool have = k < static_cast<int>(v.size());
      Put<float>(&buf, row + e.re + 4 * k, have ? v[k].real() : kPad);
      Put<float>(&buf, row + e.im + 4 * k, have ? v[k].imag() : kPad);
    }
  };
  std::int64_t written = 0;
  for (const RunRow& run : reader.runs()) {
    for (const FrozenEntry& e : reader.Frozen(run.run_id)) {
      const std::size_t row = buf.size();
      buf.resize(row + layout.size(), 0);
      Put<std::int64_t>(&buf, row + o_run, run.run_id);
      Put<double>(&buf, row + o_t, e.t);
      Put<std::int32_t>(&buf, row + o_loop, e.loop);
      Put<std::int32_t>(&buf, row + o_status, e.care_status);
      Put<std::int32_t>(&buf, row + o_path, e.care_path);
      Put<double>(&buf, row + o_lambda, e.lambda);
      Put<double>(&buf, row + o_abscissa, e.closed_abscissa);
      Put<double>(&buf, row + o_margin, e.certificate_margin);
      Put<double>(&buf, row + o_residual, e.care_residual);
      put_eig(row, eig_a, e.eig_plant);
      put_eig(row, eig_cl, e.eig_closed);
      Put<std::uint8_t>(&buf, row + o_true, e.true_computed ? 1 : 0);
      Put<double>(&buf, row + o_true_abscissa, e.true_cl_abscissa);
      Put<double>(&buf, row + o_true_margin, e.true_certificate_margin);
      put_eig(row, eig_true, e.eig_true);
      Put<std::int32_t>(&buf, row + o_margins_status, e.margins_status);
      for (int k = 0; k < kNumRecordedMargins; ++k) {
        Put<double>(&buf, row + o_margins[k], e.margins[k]);
      }
      if (buf.size() >= kBatchRows * layout.size()) {
        table.Write(buf, buf.size() / layout.size());
        written += static_cast<std::int64_t>(buf.size() / layout.size());
        buf.clear();
      }
    }
  }
  table.Write(buf, buf.size() / layout.size());
  written += static_cast<std::int64_t>(buf.size() / layout.size());
  if (written != shape.rows) {
    throw std::runtime_error("the frozen records changed while being exported (" +
                             std::to_string(shape.rows) + " rows counted, " +
                             std::to_string(written) + " read)");
  }
  Attributes attrs(t, table.dataset());
  attrs.String("description",
               "one row per frozen time and loop, frozen.bin's records (docs/results-format.md)");
  attrs.String("loop", "0: the full structure's loop, or the sequential structure's velocity "
                       "loop; 1: outer; 2: inner");
  attrs.String("eigenvalue_padding",
               "eig_*_re/im hold n_eig_* eigenvalues (float32, as stored), then NaN");
  table.Close();
}

// Removes a temporary file unless released.
class TemporaryFile {
 public:
  explicit TemporaryFile(fs::path p) : path_(std::move(p)) {}
  ~TemporaryFile() {
    if (!path_.empty()) {
      std::error_code ec;
      fs::remove(path_, ec);
    }
  }
  TemporaryFile(const TemporaryFile&) = delete;
  TemporaryFile& operator=(const TemporaryFile&) = delete;
  void Release() { path_.clear(); }

 private:
  fs::path path_;
};

void SyncPath(const fs::path& p, int flags) {
  FileDescriptor fd(::open(p.c_str(), flags | O_CLOEXEC));
  if (!fd.ok() || ::fsync(fd.get()) != 0) {
    throw FileError("cannot sync " + p.string() + ": " + std::strerror(errno), false);
  }
}

}  // namespace

Hdf5ExportSummary ExportHdf5(const fs::path& results_dir, const fs::path& out) {
  // The store as the reader sees it; what it refuses is refused here, naming the export.
  // The manifest first: a shard or an incomplete store is refused as such before its files
  // are compared with each other.
  std::optional<ResultsReader> opened;
  ManifestSummary manifest;
  try {
    try {
      manifest = ReadManifest(results_dir);
    } catch (const FileError& e) {
      if (!e.missing()) throw;
      throw std::runtime_error(results_dir.string() + " is not an icestab results directory "
                               "(no manifest.json)");
    }
  } catch (const std::runtime_error& e) {
    Refuse(results_dir, e.what());
  }
  CheckShardAndCompleteness(results_dir, manifest);
  try {
    opened.emplace(results_dir);
  } catch (const std::runtime_error& e) {
    Refuse(results_dir, e.what());
  }
  const ResultsReader& reader = *opened;
  CheckComplete(results_dir, reader, manifest);
  const std::string manifest_text = ReadFile(results_dir / "manifest.json");
  Json manifest_json;
  try {
    manifest_json = Json::parse(manifest_text);
  } catch (const Json::exception& e) {
    Refuse(results_dir, (results_dir / "manifest.json").string() + " is not JSON: " + e.what());
  }
  // Every frozen record is read (and so checked by the reader) before anything is written.
  FrozenShape shape;
  try {
    shape = MeasureFrozen(reader);
  } catch (const std::runtime_error& e) {
    Refuse(results_dir, e.what());
  } catch (const std::bad_alloc&) {  // a length in frozen.idx beyond memory
    Refuse(results_dir, (results_dir / "frozen.idx").string() +
                            " gives a run's frozen records a length larger than this machine "
                            "can hold (a damaged index)");
  } catch (const std::length_error&) {
    Refuse(results_dir, (results_dir / "frozen.idx").string() +
                            " gives a run's frozen records a length larger than this machine "
                            "can hold (a damaged index)");
  }

  if (fs::is_directory(out)) {
    throw FileError("cannot write " + out.string() + ": it is a folder", false);
  }
  if (out.has_parent_path()) {
    std::error_code ec;
    fs::create_directories(out.parent_path(), ec);
    if (ec) throw FileError("cannot create " + out.parent_path().string() + ": " + ec.message(), false);
  }
  const fs::path tmp = out.string() + ".tmp." + std::to_string(::getpid());
  TemporaryFile guard(tmp);
  {
    // Created here first for the system's reason when it cannot be (HDF5's is less clear).
    FileDescriptor fd(::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644));
    if (!fd.ok()) throw FileError("cannot write " + tmp.string() + ": " + std::strerror(errno), false);
  }
  const Target t{out};
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);  // errors are reported here, not printed
  Hdf5ExportSummary summary;
  {
    const Id fapl(t.Check(H5Pcreate(H5P_FILE_ACCESS), "H5Pcreate"), H5Pclose);
    // Closing the file fails (instead of waiting) if anything in it were still open.
    t.Check(H5Pset_fclose_degree(fapl.get(), H5F_CLOSE_SEMI), "H5Pset_fclose_degree");
    Id file(t.Check(H5Fcreate(tmp.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, fapl.get()), "H5Fcreate"),
            H5Fclose);
    summary.runs = WriteRuns(t, file.get(), results_dir, reader.runs());
    WriteFrozen(t, file.get(), reader, shape);
    {
      Id root(t.Check(H5Gopen2(file.get(), "/", H5P_DEFAULT), "H5Gopen2 /"), H5Gclose);
      Attributes attrs(t, root.get());
      Flatten(manifest_json, "", &attrs);
      summary.manifest_attributes = attrs.count();
      attrs.String("manifest_json", manifest_text);
      attrs.String("export_format", kExportFormat);
      attrs.String("exported_by", std::string("icestab ") + kVersion + " (" + kGitCommit + ")");
      t.Check(root.Close(), "H5Gclose /");
    }
    t.Check(file.Close(), "H5Fclose");
  }
  SyncPath(tmp, O_RDONLY);
  std::error_code ec;
  fs::rename(tmp, out, ec);
  if (ec) throw FileError("cannot rename " + tmp.string() + " to " + out.string() + ": " + ec.message(), false);
  guard.Release();
  SyncPath(out.has_parent_path() ? out.parent_path() : fs::path("."), O_RDONLY | O_DIRECTORY);
  summary.frozen_rows = shape.rows;
  summary.eig_A_width = shape.a;
  summary.eig_cl_width = shape.cl;
  summary.eig_true_width = shape.tr;
  return summary;
}

}  // namespace icestab
