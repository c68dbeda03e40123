// SPDX-License-Identifier: GPL-3.0-or-later
#include "icestab/analysis/margin_envelope.hpp"

#include <cmath>
#include <map>
#include <tuple>

#include "icestab/control/margins.hpp"

namespace icestab {
namespace {

constexpr int kMarginsOk = 1;  // MarginStatus::kOk as stored in frozen.bin

// Indices into FrozenEntry::margins, in VisitRecordedMargins order (control/margins.hpp).
static_assert(kNumRecordedMargins == 15, "the recorded margins changed: update these indices");
constexpr int kPmE = 2, kDelayE = 4, kPmT = 7, kDelayT = 9, kDiskAlpha = 12;

struct Cell {
  QuantileSketch pm_e, pm_t, delay_e, delay_t, alpha;
  std::int64_t designs = 0, failed = 0;
};

struct Accumulator {
  GroupMarginEnvelope env;
  std::map<std::int64_t, Cell> cells;  // key: t in microseconds
};

}  // namespace

std::vector<GroupMarginEnvelope> ComputeMarginEnvelopes(const ResultsReader& store) {
  std::map<std::tuple<std::string, double, int>, Accumulator> groups;
  for (const RunRow& row : store.runs()) {
    const std::vector<FrozenEntry> frozen = store.Frozen(row.run_id);
    Accumulator* acc = nullptr;
    for (std::size_t i = 0; i < frozen.size(); ++i) {
      const FrozenEntry& f = frozen[i];
      if (f.margins_status == 0) continue;
      // One design per frozen time: the later loops of a time repeat its margins.
      if (i > 0 && frozen[i - 1].t == f.t) continue;
      if (acc == nullptr) {
        auto [it, fresh] = groups.try_emplace({row.variant, row.kappa, row.steps});
        acc = &it->second;
        if (fresh) {
          acc->env.variant = row.variant;
          acc->env.kappa = row.kappa;
          acc->env.steps = row.steps;
        }
        ++acc->env.runs;
      }
      Cell& c = acc->cells[std::llround(f.t * 1e6)];
      if (f.margins_status != kMarginsOk) {
        ++c.failed;
        continue;
      }
      ++c.designs;
      c.pm_e.Add(f.margins[kPmE]);
      c.pm_t.Add(f.margins[kPmT]);
      c.delay_e.Add(f.margins[kDelayE]);
      c.delay_t.Add(f.margins[kDelayT]);
      c.alpha.Add(f.margins[kDiskAlpha]);
    }
  }
  std::vector<GroupMarginEnvelope> out;
  for (auto& [key, acc] : groups) {
    for (const auto& [t_us, c] : acc.cells) {
      MarginEnvelopeRow r;
      r.t = static_cast<double>(t_us) * 1e-6;
      r.pm_deg_e = SpreadOf(c.pm_e);
      r.pm_deg_t = SpreadOf(c.pm_t);
      r.delay_margin_s_e = SpreadOf(c.delay_e);
      r.delay_margin_s_t = SpreadOf(c.delay_t);
      r.disk_alpha = SpreadOf(c.alpha);
      r.designs = c.designs;
      r.failed = c.failed;
      acc.env.rows.push_back(r);
    }
    out.push_back(std::move(acc.env));
  }
  return out;
}

}  // namespace icestab
