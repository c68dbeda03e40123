// SPDX-License-Identifier: GPL-3.0-or-later
#include "icestab/common/toml_reader.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "icestab/common/io.hpp"

namespace icestab {
namespace {

std::string FormatNumber(double v) {
  std::ostringstream out;
  out.precision(12);
  out << v;
  return out.str();
}

std::string NodeText(const toml::node& node) {
  std::ostringstream out;
  if (node.is_string()) {
    out << '"' << node.as_string()->get() << '"';
  } else if (node.is_table()) {
    out << "a table";
  } else if (node.is_array_of_tables()) {
    out << "an array of tables";
  } else {
    node.visit([&out](const auto& v) { out << v; });
  }
  std::string s = out.str();
  if (s.size() > 80) s = s.substr(0, 77) + "...";
  return s;
}

std::string TypeName(const toml::node& node) {
  switch (node.type()) {
    case toml::node_type::string: return "a string";
    case toml::node_type::integer: return "an integer";
    case toml::node_type::floating_point: return "a float";
    case toml::node_type::boolean: return "a boolean";
    case toml::node_type::table: return "a table";
    case toml::node_type::array: return "an array";
    default: return "a date/time";
  }
}

// Levenshtein distance, for "did you mean" on unknown keys.
std::size_t EditDistance(std::string_view a, std::string_view b) {
  std::vector<std::size_t> prev(b.size() + 1), cur(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) prev[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    cur[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t sub = prev[j - 1] + (a[i - 1] == b[j - 1] ? 0 : 1);
      cur[j] = std::min({prev[j] + 1, cur[j - 1] + 1, sub});
    }
    std::swap(prev, cur);
  }
  return prev[b.size()];
}

std::string JoinQuoted(const std::vector<std::string>& items) {
  std::string out;
  for (std::size_t i = 0; i < items.size(); ++i) {
    if (i > 0) out += i + 1 == items.size() ? " or " : ", ";
    out += '"' + items[i] + '"';
  }
  return out;
}

}  // namespace

// ---------------------------------------------------------------- NumberRule

NumberRule NumberRule::Any(std::string unit) { return NumberRule{.unit = std::move(unit)}; }
NumberRule NumberRule::Positive(std::string unit) {
  return NumberRule{.min = 0.0, .min_exclusive = true, .unit = std::move(unit)};
}
NumberRule NumberRule::NonNegative(std::string unit) {
  return NumberRule{.min = 0.0, .unit = std::move(unit)};
}
NumberRule NumberRule::Negative(std::string unit) {
  return NumberRule{.max = 0.0, .max_exclusive = true, .unit = std::move(unit)};
}
NumberRule NumberRule::Closed(double lo, double hi, std::string unit) {
  return NumberRule{.min = lo, .max = hi, .unit = std::move(unit)};
}

bool NumberRule::Admits(double v) const {
  if (!std::isfinite(v)) return false;
  if (min_exclusive ? !(v > min) : !(v >= min)) return false;
  if (max_exclusive ? !(v < max) : !(v <= max)) return false;
  return true;
}

std::string NumberRule::Describe() const {
  std::string s = "a finite number";
  const bool has_min = std::isfinite(min);
  const bool has_max = std::isfinite(max);
  if (has_min && has_max && !min_exclusive && !max_exclusive) {
    s += " in [" + FormatNumber(min) + ", " + FormatNumber(max) + "]";
  } else {
    if (has_min) s += std::string(min_exclusive ? " > " : " >= ") + FormatNumber(min);
    if (has_min && has_max) s += " and";
    if (has_max) s += std::string(max_exclusive ? " < " : " <= ") + FormatNumber(max);
  }
  if (!unit.empty()) s += " (" + unit + ")";
  return s;
}

// ---------------------------------------------------------------- TomlDocument

TomlDocument::TomlDocument(const std::filesystem::path& path, std::string label)
    : path_(path), label_(label.empty() ? path.string() : std::move(label)) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) {
    throw InputError({InputProblem{.file = label_,
                                   .problem = std::filesystem::exists(path, ec)
                                                  ? "not a regular file"
                                                  : "file not found",
                                   .allowed = "an existing TOML file"}});
  }
  std::string text;
  try {
    text = ReadFile(path);
  } catch (const FileError& e) {
    throw InputError({InputProblem{.file = label_, .problem = e.what()}});
  }
  try {
    root_ = toml::parse(text, path.string());
  } catch (const toml::parse_error& err) {
    throw InputError({InputProblem{.file = label_,
                                   .line = static_cast<int>(err.source().begin.line),
                                   .column = static_cast<int>(err.source().begin.column),
                                   .problem = "TOML syntax error: " + std::string(err.description()),
                                   .allowed = "valid TOML (https://toml.io)"}});
  }
}

TomlSection TomlDocument::Root() { return TomlSection(this, &root_, "", nullptr); }

void TomlDocument::AddProblem(const toml::node* node, std::string key, std::string problem,
                              std::string given, std::string allowed) {
  InputProblem p{.file = label_,
                 .key = std::move(key),
                 .problem = std::move(problem),
                 .given = std::move(given),
                 .allowed = std::move(allowed)};
  if (node != nullptr) {
    p.line = static_cast<int>(node->source().begin.line);
    p.column = static_cast<int>(node->source().begin.column);
  } else {
    p.line = 1;
  }
  problems_.push_back(std::move(p));
}

void TomlDocument::CheckUnknown(const toml::table& table, const std::string& prefix) {
  for (const auto& [key_obj, node] : table) {
    const std::string key(key_obj.str());
    const std::string dotted = prefix.empty() ? key : prefix + "." + key;
    if (used_.count(dotted) == 0) {
      std::string allowed;
      const auto it = known_.find(prefix);
      if (it != known_.end() && !it->second.empty()) {
        std::string best;
        std::size_t best_d = 3;  // suggest only close matches
        std::vector<std::string> keys(it->second.begin(), it->second.end());
        for (const std::string& k : keys) {
          const std::size_t d = EditDistance(key, k);
          if (d < best_d) {
            best_d = d;
            best = k;
          }
        }
        allowed = (best.empty() ? "" : "did you mean \"" + best + "\"? ") + "keys here are " +
                  JoinQuoted(keys);
      }
      // Report at the key's own position (toml++ gives the key a source region).
      InputProblem p{.file = label_,
                     .line = static_cast<int>(key_obj.source().begin.line),
                     .column = static_cast<int>(key_obj.source().begin.column),
                     .key = dotted,
                     .problem = "unknown key",
                     .given = NodeText(node),
                     .allowed = allowed};
      if (p.line == 0) {
        p.line = static_cast<int>(node.source().begin.line);
        p.column = static_cast<int>(node.source().begin.column);
      }
      problems_.push_back(std::move(p));
      continue;
    }
    if (const toml::table* sub = node.as_table()) {
      CheckUnknown(*sub, dotted);
    } else if (const toml::array* arr = node.as_array(); arr && arr->is_array_of_tables()) {
      for (std::size_t i = 0; i < arr->size(); ++i) {
        CheckUnknown(*arr->get(i)->as_table(), dotted + "[" + std::to_string(i) + "]");
      }
    }
  }
}

void TomlDocument::Finish() {
  CheckUnknown(root_, "");
  if (!problems_.empty()) {
    std::stable_sort(problems_.begin(), problems_.end(),
                     [](const InputProblem& a, const InputProblem& b) {
                       return std::tie(a.line, a.column) < std::tie(b.line, b.column);
                     });
    throw InputError(problems_);
  }
}

// ---------------------------------------------------------------- TomlSection

TomlSection::TomlSection(TomlDocument* doc, const toml::table* table, std::string path,
                         const toml::node* where)
    : doc_(doc), table_(table), path_(std::move(path)), where_(where) {}

TomlSection TomlSection::WithFallback(const TomlSection& fallback) const {
  TomlSection s = *this;
  s.fallback_.clear();
  s.fallback_.push_back(fallback);
  return s;
}

std::string TomlSection::Dotted(std::string_view key) const {
  return path_.empty() ? std::string(key) : path_ + "." + std::string(key);
}

TomlSection::Found TomlSection::Find(std::string_view key) const {
  doc_->MarkKnown(path_, key);
  if (table_ != nullptr) {
    if (const toml::node* n = table_->get(key)) {
      doc_->MarkUsed(Dotted(key));
      // A file-level value overridden here is still a known, meaningful key there.
      for (const TomlSection* f = fallback_.empty() ? nullptr : &fallback_.front(); f != nullptr;
           f = f->fallback_.empty() ? nullptr : &f->fallback_.front()) {
        doc_->MarkKnown(f->path_, key);
        if (f->table_ != nullptr && f->table_->contains(key)) doc_->MarkUsed(f->Dotted(key));
      }
      return {n, this};
    }
  }
  if (!fallback_.empty()) return fallback_.front().Find(key);
  return {};
}

bool TomlSection::Has(std::string_view key) const {
  if (table_ != nullptr && table_->contains(key)) return true;
  return !fallback_.empty() && fallback_.front().Has(key);
}

void TomlSection::Missing(std::string_view key, const std::string& allowed) const {
  if (missing_reported_) return;  // the whole table was reported missing already
  // A table given only in the fallback: the key is missing there, where the user wrote it.
  if (table_ == nullptr && !fallback_.empty() && fallback_.front().exists()) {
    fallback_.front().Missing(key, allowed);
    return;
  }
  doc_->AddProblem(where_, Dotted(key), "missing required key", "", allowed);
}

void TomlSection::Problem(std::string_view key, std::string problem, std::string given,
                          std::string allowed) const {
  const toml::node* n = nullptr;
  const TomlSection* owner = this;
  if (table_ != nullptr) n = table_->get(key);
  if (n == nullptr && !fallback_.empty()) {
    const Found f = fallback_.front().Find(key);
    n = f.node;
    if (f.owner) owner = f.owner;
  }
  // A key a reader examined and rejected is known: do not also call it "unknown".
  doc_->MarkKnown(owner->path_, key);
  doc_->MarkUsed(owner->Dotted(key));
  doc_->AddProblem(n != nullptr ? n : where_, owner->Dotted(key), std::move(problem),
                   std::move(given), std::move(allowed));
}

const toml::node* TomlSection::Raw(std::string_view key) { return Find(key).node; }

void TomlSection::ProblemAt(const toml::node* node, std::string_view key, std::string problem,
                            std::string given, std::string allowed) const {
  // Name the key where it is written: here, or in the fallback that supplied it.
  if ((table_ == nullptr || table_->get(key) == nullptr) && !fallback_.empty()) {
    fallback_.front().ProblemAt(node, key, std::move(problem), std::move(given),
                                std::move(allowed));
    return;
  }
  doc_->AddProblem(node != nullptr ? node : where_, Dotted(key), std::move(problem),
                   std::move(given), std::move(allowed));
}

std::string TomlSection::Text(const toml::node& node) { return NodeText(node); }

std::string TomlSection::Given(std::string_view key) const {
  const toml::node* n = table_ != nullptr ? table_->get(key) : nullptr;
  if (n == nullptr && !fallback_.empty()) return fallback_.front().Given(key);
  return n != nullptr ? NodeText(*n) : std::string();
}

double TomlSection::Number(std::string_view key, const NumberRule& rule) {
  const Found f = Find(key);
  if (f.node == nullptr) {
    Missing(key, rule.Describe());
    return std::numeric_limits<double>::quiet_NaN();
  }
  double v = 0.0;
  if (const auto* i = f.node->as_integer()) {
    v = static_cast<double>(i->get());
  } else if (const auto* d = f.node->as_floating_point()) {
    v = d->get();
  } else {
    doc_->AddProblem(f.node, f.owner->Dotted(key), "wrong type: " + TypeName(*f.node),
                     NodeText(*f.node), rule.Describe());
    return std::numeric_limits<double>::quiet_NaN();
  }
  if (!rule.Admits(v)) {
    doc_->AddProblem(f.node, f.owner->Dotted(key), "value out of range", NodeText(*f.node),
                     rule.Describe());
    return std::numeric_limits<double>::quiet_NaN();
  }
  return v;
}

double TomlSection::Number(std::string_view key, const NumberRule& rule, double default_value) {
  if (!Has(key)) {
    Find(key);  // mark the key as known for suggestions
    return default_value;
  }
  const double v = Number(key, rule);
  return std::isnan(v) ? default_value : v;
}

std::int64_t TomlSection::Integer(std::string_view key, std::int64_t min, std::int64_t max) {
  const std::string allowed =
      "an integer in [" + std::to_string(min) + ", " + std::to_string(max) + "]";
  const Found f = Find(key);
  if (f.node == nullptr) {
    Missing(key, allowed);
    return min;
  }
  const auto* i = f.node->as_integer();
  if (i == nullptr) {
    doc_->AddProblem(f.node, f.owner->Dotted(key), "wrong type: " + TypeName(*f.node),
                     NodeText(*f.node), allowed);
    return min;
  }
  if (i->get() < min || i->get() > max) {
    doc_->AddProblem(f.node, f.owner->Dotted(key), "value out of range", NodeText(*f.node),
                     allowed);
    return min;
  }
  return i->get();
}

std::int64_t TomlSection::Integer(std::string_view key, std::int64_t min, std::int64_t max,
                                  std::int64_t default_value) {
  if (!Has(key)) {
    Find(key);
    return default_value;
  }
  return Integer(key, min, max);
}

bool TomlSection::Bool(std::string_view key, bool default_value) {
  const Found f = Find(key);
  if (f.node == nullptr) return default_value;
  if (const auto* b = f.node->as_boolean()) return b->get();
  doc_->AddProblem(f.node, f.owner->Dotted(key), "wrong type: " + TypeName(*f.node),
                   NodeText(*f.node), "true or false");
  return default_value;
}

std::string TomlSection::String(std::string_view key, const std::vector<std::string>& allowed) {
  const std::string allowed_text = allowed.empty() ? "a string" : "one of " + JoinQuoted(allowed);
  const Found f = Find(key);
  if (f.node == nullptr) {
    Missing(key, allowed_text);
    return {};
  }
  const auto* s = f.node->as_string();
  if (s == nullptr) {
    doc_->AddProblem(f.node, f.owner->Dotted(key), "wrong type: " + TypeName(*f.node),
                     NodeText(*f.node), allowed_text);
    return {};
  }
  if (!allowed.empty() &&
      std::find(allowed.begin(), allowed.end(), s->get()) == allowed.end()) {
    doc_->AddProblem(f.node, f.owner->Dotted(key), "value not allowed", NodeText(*f.node),
                     allowed_text);
    return {};
  }
  return s->get();
}

std::string TomlSection::String(std::string_view key, const std::vector<std::string>& allowed,
                                const std::string& default_value) {
  if (!Has(key)) {
    Find(key);
    return default_value;
  }
  std::string v = String(key, allowed);
  return v.empty() && !allowed.empty() ? default_value : v;
}

std::optional<std::vector<double>> TomlSection::NumberList(std::string_view key,
                                                           const NumberRule& rule,
                                                           std::size_t min_length) {
  const Found f = Find(key);
  if (f.node == nullptr) return std::nullopt;
  std::vector<double> out;
  const std::string allowed = "a number or a list of at least " + std::to_string(min_length) +
                              " numbers, each " + rule.Describe();
  auto take = [&](const toml::node& n) {
    double v = 0.0;
    if (const auto* i = n.as_integer()) {
      v = static_cast<double>(i->get());
    } else if (const auto* d = n.as_floating_point()) {
      v = d->get();
    } else {
      doc_->AddProblem(&n, f.owner->Dotted(key), "wrong type: " + TypeName(n), NodeText(n),
                       allowed);
      return false;
    }
    if (!rule.Admits(v)) {
      doc_->AddProblem(&n, f.owner->Dotted(key), "value out of range", NodeText(n), allowed);
      return false;
    }
    out.push_back(v);
    return true;
  };
  bool ok = true;
  if (const toml::array* arr = f.node->as_array()) {
    for (const toml::node& n : *arr) ok = take(n) && ok;
    if (ok && arr->size() < min_length) {
      doc_->AddProblem(f.node, f.owner->Dotted(key),
                       arr->empty() ? "empty list" : "list too short", NodeText(*f.node),
                       allowed);
      ok = false;
    }
  } else {
    ok = take(*f.node);
  }
  if (!ok) return std::vector<double>{};
  return out;
}

TomlSection TomlSection::Table(std::string_view key, bool required) {
  doc_->MarkKnown(path_, key);
  const toml::node* n = table_ != nullptr ? table_->get(key) : nullptr;
  TomlSection result(doc_, nullptr, Dotted(key), n != nullptr ? n : where_);
  if (!fallback_.empty()) {
    TomlSection fb = fallback_.front().Table(key, false);
    if (fb.exists() || !fb.fallback_.empty()) result.fallback_.push_back(std::move(fb));
  }
  if (n != nullptr) {
    doc_->MarkUsed(Dotted(key));
    if (const toml::table* t = n->as_table()) {
      result.table_ = t;
    } else {
      doc_->AddProblem(n, Dotted(key), "wrong type: " + TypeName(*n), NodeText(*n),
                       "a table [" + Dotted(key) + "]");
    }
  } else if (required && result.fallback_.empty()) {
    Missing(key, "a table [" + Dotted(key) + "]");
    result.missing_reported_ = true;
  }
  return result;
}

std::vector<TomlSection> TomlSection::TableArray(std::string_view key, bool required) {
  std::vector<TomlSection> out;
  const Found f = Find(key);
  if (f.node == nullptr) {
    if (required) Missing(key, "one or more tables [[" + Dotted(key) + "]]");
    return out;
  }
  const toml::array* arr = f.node->as_array();
  if (arr == nullptr || !arr->is_array_of_tables()) {
    doc_->AddProblem(f.node, Dotted(key), "wrong type: " + TypeName(*f.node), NodeText(*f.node),
                     "one or more tables [[" + Dotted(key) + "]]");
    return out;
  }
  for (std::size_t i = 0; i < arr->size(); ++i) {
    const toml::node* n = arr->get(i);
    // Named where it is written (a fallback's array is under the fallback's path).
    out.emplace_back(doc_, n->as_table(), f.owner->Dotted(key) + "[" + std::to_string(i) + "]",
                     n);
  }
  return out;
}

// ---------------------------------------------------------------- paths

std::optional<std::filesystem::path> ResolveInputPath(const std::string& named,
                                                      const std::filesystem::path& from_file) {
  namespace fs = std::filesystem;
  std::error_code ec;
  const fs::path p(named);
  if (p.is_absolute()) {
    return fs::exists(p, ec) ? std::optional<fs::path>(p) : std::nullopt;
  }
  if (fs::exists(p, ec)) return p;
  fs::path dir = fs::absolute(from_file, ec).parent_path();
  while (!dir.empty()) {
    const fs::path candidate = dir / p;
    if (fs::exists(candidate, ec)) return candidate;
    if (dir == dir.root_path()) break;
    dir = dir.parent_path();
  }
  return std::nullopt;
}

}  // namespace icestab
