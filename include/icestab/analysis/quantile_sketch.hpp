// SPDX-License-Identifier: GPL-3.0-or-later
#pragma once
/// @file A mergeable, bounded-memory quantile summary (a deterministic compactor hierarchy in
/// the manner of Manku–Rajagopalan–Lindsay / KLL): exact while it holds at most `capacity`
/// values, then each level that fills is sorted and every other value (alternating offset, so
/// the result is deterministic) is promoted to the next level with twice the weight. The rank
/// error after n values is at most n·⌈log2(n / capacity)⌉ / capacity — with capacity 512 and
/// 10⁶ values, under 2.2% of the ranks; min and max are always exact. Memory is
/// O(capacity·log(n/capacity)) doubles. Merging two summaries in a fixed order gives the same
/// result every time. Not thread-safe; one summary per cell, merged in index order.

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

namespace icestab {

class QuantileSketch {
 public:
  explicit QuantileSketch(std::size_t capacity = 512) : capacity_(capacity) {}

  void Add(double v) {
    if (std::isnan(v)) return;
    min_ = std::min(min_, v);
    max_ = std::max(max_, v);
    ++count_;
    AddAt(0, v);
  }

  /// Adds every value of `other` (same capacity expected).
  void Merge(const QuantileSketch& other) {
    if (other.count_ == 0) return;
    min_ = std::min(min_, other.min_);
    max_ = std::max(max_, other.max_);
    count_ += other.count_;
    for (std::size_t l = 0; l < other.levels_.size(); ++l) {
      for (double v : other.levels_[l]) AddAt(l, v);
    }
  }

  std::uint64_t count() const { return count_; }
  bool exact() const { return levels_.size() <= 1; }
  double min() const { return count_ ? min_ : std::numeric_limits<double>::quiet_NaN(); }
  double max() const { return count_ ? max_ : std::numeric_limits<double>::quiet_NaN(); }

  /// The q-quantile (0 ≤ q ≤ 1) by the nearest-rank rule on the weighted values: the smallest
  /// value whose cumulative weight reaches ⌈q·n⌉ (q = 0 gives min, q = 1 max). Exact while
  /// exact() holds. NaN when empty.
  double Quantile(double q) const {
    if (count_ == 0) return std::numeric_limits<double>::quiet_NaN();
    if (q <= 0.0) return min_;
    if (q >= 1.0) return max_;
    std::vector<std::pair<double, std::uint64_t>> items;
    for (std::size_t l = 0; l < levels_.size(); ++l) {
      for (double v : levels_[l]) items.emplace_back(v, std::uint64_t{1} << l);
    }
    std::sort(items.begin(), items.end());
    std::uint64_t total = 0;
    for (const auto& it : items) total += it.second;
    const double target = std::ceil(q * static_cast<double>(total));
    std::uint64_t cum = 0;
    for (const auto& it : items) {
      cum += it.second;
      if (static_cast<double>(cum) >= target) return it.first;
    }
    return max_;
  }

 private:
  void AddAt(std::size_t level, double v) {
    if (levels_.size() <= level) {
      levels_.resize(level + 1);
      toggles_.resize(level + 1, 0);
    }
    levels_[level].push_back(v);
    if (levels_[level].size() >= capacity_) Compact(level);
  }

  void Compact(std::size_t level) {
    std::vector<double> buf;
    buf.swap(levels_[level]);
    std::sort(buf.begin(), buf.end());
    const std::size_t offset = toggles_[level];
    toggles_[level] ^= 1;
    // An odd count keeps one value back at this level (the largest or the smallest, alternating)
    // so that the total weight stays exact; the even rest is halved.
    std::size_t begin = 0, end = buf.size();
    double kept = 0.0;
    const bool odd = buf.size() % 2 == 1;
    if (odd) {
      if (offset == 0) {
        kept = buf[--end];
      } else {
        kept = buf[begin++];
      }
    }
    for (std::size_t i = begin + offset; i < end; i += 2) AddAt(level + 1, buf[i]);
    if (odd) levels_[level].push_back(kept);
  }

  std::size_t capacity_;
  std::uint64_t count_ = 0;
  double min_ = std::numeric_limits<double>::infinity();
  double max_ = -std::numeric_limits<double>::infinity();
  std::vector<std::vector<double>> levels_;
  std::vector<unsigned char> toggles_;
};

}  // namespace icestab
