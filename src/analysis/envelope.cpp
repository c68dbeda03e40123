// SPDX-License-Identifier: GPL-3.0-or-later
#include "icestab/analysis/envelope.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <tuple>

namespace icestab {
namespace {

struct Cell {
  QuantileSketch cl, lambda, margin, ol;
  std::int64_t stable = 0, total = 0;
};

struct Accumulator {
  GroupEnvelope env;
  std::map<std::int64_t, Cell> cells;  // key: t in microseconds
};

}  // namespace

Spread SpreadOf(const QuantileSketch& s) {
  Spread p;
  p.n = s.count();
  p.exact = s.exact();
  p.min = s.min();
  p.p05 = s.Quantile(0.05);
  p.median = s.Quantile(0.5);
  p.p95 = s.Quantile(0.95);
  p.max = s.max();
  return p;
}

std::vector<GroupEnvelope> ComputeEnvelopes(const ResultsReader& store) {
  std::map<GroupKey, Accumulator> groups;
  for (const RunRow& row : store.runs()) {
    const std::vector<FrozenEntry> frozen = store.Frozen(row.run_id);
    std::map<int, bool> counted;
    for (const FrozenEntry& f : frozen) {
      GroupKey key{row.variant, row.kappa, row.steps, f.loop};
      Accumulator& acc = groups[key];
      if (!counted[f.loop]) {
        counted[f.loop] = true;
        if (acc.env.runs == 0) {
          acc.env.key = key;
          acc.env.worst_margin = std::numeric_limits<double>::infinity();
          acc.env.least_damping = std::numeric_limits<double>::infinity();
        }
        ++acc.env.runs;
      }
      Cell& c = acc.cells[std::llround(f.t * 1e6)];
      c.cl.Add(f.closed_abscissa);
      c.lambda.Add(f.lambda);
      c.margin.Add(f.certificate_margin);
      double ol = -std::numeric_limits<double>::infinity();
      for (const auto& e : f.eig_plant) ol = std::max(ol, static_cast<double>(e.real()));
      if (!f.eig_plant.empty()) c.ol.Add(ol);
      ++c.total;
      if (f.closed_abscissa < 0.0) ++c.stable;
      if (f.certificate_margin < acc.env.worst_margin) {
        acc.env.worst_margin = f.certificate_margin;
        acc.env.worst_margin_run = row.run_id;
        acc.env.worst_margin_t = f.t;
      }
      for (const auto& e : f.eig_closed) {
        if (e.imag() <= 0.0f) continue;
        const double mag = std::abs(std::complex<double>(e.real(), e.imag()));
        const double zeta = -e.real() / mag;
        if (zeta < acc.env.least_damping) {
          acc.env.least_damping = zeta;
          acc.env.least_damped_freq = mag;
          acc.env.least_damped_run = row.run_id;
          acc.env.least_damped_t = f.t;
        }
      }
    }
  }
  std::vector<GroupEnvelope> out;
  for (auto& [key, acc] : groups) {
    for (const auto& [t_us, c] : acc.cells) {
      EnvelopeRow r;
      r.t = t_us * 1e-6;
      r.cl_abscissa = SpreadOf(c.cl);
      r.lambda = SpreadOf(c.lambda);
      r.margin = SpreadOf(c.margin);
      r.ol_abscissa = SpreadOf(c.ol);
      r.fraction_stable = c.total > 0 ? static_cast<double>(c.stable) / c.total : 0.0;
      acc.env.rows.push_back(r);
    }
    out.push_back(std::move(acc.env));
  }
  return out;
}

std::vector<GroupLtvWindowEnvelope> ComputeLtvWindowEnvelopes(const ResultsReader& store) {
  struct WindowCell {
    QuantileSketch log_growth;
    std::int64_t growing = 0;
  };
  struct WindowAccumulator {
    GroupLtvWindowEnvelope env;
    std::map<std::int64_t, WindowCell> cells;  // key: t in microseconds
  };
  std::map<std::tuple<std::string, double, int>, WindowAccumulator> groups;
  if (!store.has_ltv_windows()) return {};
  for (const RunRow& row : store.runs()) {
    const std::optional<std::vector<LtvWindow>> series = store.LtvWindows(row.run_id);
    if (!series) continue;
    auto [it, fresh] = groups.try_emplace({row.variant, row.kappa, row.steps});
    WindowAccumulator& acc = it->second;
    if (fresh) {
      acc.env.variant = row.variant;
      acc.env.kappa = row.kappa;
      acc.env.steps = row.steps;
    }
    ++acc.env.runs;
    if (series->empty()) ++acc.env.runs_no_window;
    for (const LtvWindow& w : *series) {
      WindowCell& c = acc.cells[std::llround(w.t_s * 1e6)];
      c.log_growth.Add(w.log_growth);
      if (w.log_growth > 0.0) ++c.growing;
    }
  }
  std::vector<GroupLtvWindowEnvelope> out;
  for (auto& [key, acc] : groups) {
    for (const auto& [t_us, c] : acc.cells) {
      LtvWindowEnvelopeRow r;
      r.t_s = static_cast<double>(t_us) * 1e-6;
      r.log_growth = SpreadOf(c.log_growth);
      r.growing = c.growing;
      acc.env.rows.push_back(r);
    }
    out.push_back(std::move(acc.env));
  }
  return out;
}

}  // namespace icestab
