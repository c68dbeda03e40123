// SPDX-License-Identifier: GPL-3.0-or-later
#include "worst_design.hpp"

#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <exception>
#include <optional>
#include <variant>

#include "icestab/campaign/campaign.hpp"
#include "icestab/common/text.hpp"
#include "icestab/sim/flight.hpp"

namespace icestab::report {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr int kWcE = 3, kWcT = 8;  // VisitRecordedMargins indices of wc_e, wc_t

// Whether a re-flown margin reproduces the stored one: both NaN, equal (±∞ too), or within
// kReproducedRelTol relative.
bool Reproduced(double stored, double reflown) {
  if (std::isnan(stored) || std::isnan(reflown)) return std::isnan(stored) && std::isnan(reflown);
  if (stored == reflown) return true;
  if (std::isinf(stored) || std::isinf(reflown)) return false;
  return std::abs(stored - reflown) <=
         kReproducedRelTol * std::max(std::abs(stored), std::abs(reflown));
}

// L = K̄_p (sI − Ā_p)⁻¹ B̄_p of a full-structure record's true loop (K̄_p = [K̄, 0] on the
// actuator states; the believed loop when the plant was the design model at that time):
// the loop as flown broken at the plant inputs (docs/margins.md).
std::optional<std::string> LqrLoop(const FrozenRecord& r, LoopTransfer* loop) {
  const TrueLoop& t = r.true_loop;
  const Eigen::MatrixXd A =
      t.Abar_plant.rows() > 0 ? Eigen::MatrixXd(t.Abar_plant) : Eigen::MatrixXd(r.design.Abar);
  const Eigen::MatrixXd B =
      t.Abar_plant.rows() > 0 ? Eigen::MatrixXd(t.Bbar_plant) : Eigen::MatrixXd(r.design.Bbar);
  const int n = static_cast<int>(A.rows());
  const int nk = static_cast<int>(r.design.K.cols());
  if (B.cols() != 2 || r.design.K.rows() != 2 || nk > n) {
    return "the design's gain does not fit its loop plant (" + std::to_string(r.design.K.rows()) +
           "x" + std::to_string(nk) + " gain, " + std::to_string(n) + " states)";
  }
  Eigen::MatrixXd Dc = Eigen::MatrixXd::Zero(2, n);
  Dc.leftCols(nk) = -r.design.K;
  const MarginStatus s =
      ComposeLoop(A, B, Eigen::MatrixXd::Identity(n, n), Eigen::MatrixXd::Zero(n, 2),
                  Eigen::MatrixXd::Zero(0, 0), Eigen::MatrixXd::Zero(0, n),
                  Eigen::MatrixXd::Zero(2, 0), Dc, loop);
  if (s != MarginStatus::kOk)
    return "the loop could not be composed (" + std::string(ToString(s)) + ")";
  return std::nullopt;
}

// The channel loops of L(jω) at each frequency of `grid`.
std::vector<ResponsePoint> Response(const WorstDesign& d, const std::vector<double>& grid) {
  using Complex = std::complex<double>;
  const Eigen::Index n = d.A.rows();
  std::vector<ResponsePoint> out;
  out.reserve(grid.size());
  for (double w : grid) {
    const Eigen::MatrixXcd M =
        Complex(0.0, w) * Eigen::MatrixXcd::Identity(n, n) - d.A.cast<Complex>();
    const Eigen::MatrixXcd X = M.partialPivLu().solve(d.B.cast<Complex>());
    const Eigen::Matrix2cd L = d.C.cast<Complex>() * X + d.D.cast<Complex>();
    ResponsePoint p;
    p.w_rad_s = w;
    p.channel[0] = L(0, 0) - L(0, 1) * L(1, 0) / (1.0 + L(1, 1));
    p.channel[1] = L(1, 1) - L(1, 0) * L(0, 1) / (1.0 + L(0, 0));
    out.push_back(p);
  }
  return out;
}

// The stored margins of d's design (frozen.bin), or why there are none.
std::optional<std::string> ReadStored(const ResultsReader& store, WorstDesign* d) {
  const std::vector<FrozenEntry> stored = store.Frozen(d->run_id);
  const auto entry =
      std::find_if(stored.begin(), stored.end(), [&](const FrozenEntry& e) { return e.t == d->t; });
  if (entry == stored.end() || entry->margins_status != 1) {
    return "the store has no design with margins at t = " + FormatExact(d->t) + " s";
  }
  d->stored = entry->margins;
  return std::nullopt;
}

// Re-flies d's run and fills its loop and response, or returns why not. d->stored is read.
std::optional<std::string> Refly(const Campaign& c, WorstDesign* d) {
  if (d->run_id >= c.run_count) {
    return "run " + std::to_string(d->run_id) + " is not in campaign.toml (" +
           std::to_string(c.run_count) + " runs)";
  }
  FlightSpec flight = FlightForRun(c, DescribeRun(c, d->run_id));
  const auto* lqr = std::get_if<ArsLqrSpec>(&flight.controller);
  if (lqr == nullptr) return std::string("not an ARS-LQR run");
  if (lqr->options.structure != ServoStructure::kFull) {
    return std::string(
        "the sequential structure's loop is not drawn: its records hold each loop's own plant "
        "block, not the plant's Jacobians that couple the loops (docs/report.md)");
  }
  flight.loop.record_time_series = false;
  flight.loop.record_frozen = true;
  const FlightResult r = Fly(flight);
  const auto rec = std::find_if(r.loop.frozen.begin(), r.loop.frozen.end(),
                                [&](const FrozenRecord& f) { return f.t == d->t; });
  if (rec == r.loop.frozen.end()) {
    return "the re-flown run (" + std::string(ToString(r.status)) +
           ") has no design at t = " + FormatExact(d->t) + " s";
  }
  int k = 0;
  std::string differs;
  VisitRecordedMargins(rec->margins, [&](const char* name, double v) {
    if (differs.empty() && !Reproduced(d->stored[k], v)) {
      differs = std::string(name) + ": stored " + FormatExact(d->stored[k]) + ", re-flown " +
                FormatExact(v);
    }
    ++k;
  });
  if (!differs.empty()) return "the re-flown design differs from the stored one (" + differs + ")";
  LoopTransfer loop;
  if (auto why = LqrLoop(*rec, &loop)) return why;
  MarginAnalyzer analyzer;
  const LoopMargins& m = analyzer.Compute(loop);
  if (m.status != MarginStatus::kOk) {
    return "the margins of the drawn loop could not be computed (" +
           std::string(ToString(m.status)) + ")";
  }
  d->disk_w = {m.e.disk_w, m.t.disk_w, m.disk_w};
  d->A = loop.A;
  d->B = loop.B;
  d->C = loop.C;
  d->D = loop.D;
  d->response = Response(*d, ResponseGrid({d->stored[kWcE], d->stored[kWcT], d->disk_w[0],
                                           d->disk_w[1], d->disk_w[2]}));
  return std::nullopt;
}

}  // namespace

std::vector<double> ResponseGrid(const std::vector<double>& exact_w) {
  constexpr int kPerDecade = 40, kFirstDecade = -4, kLastDecade = 3;
  std::vector<double> w;
  for (int i = 0; i <= kPerDecade * (kLastDecade - kFirstDecade); ++i) {
    w.push_back(std::pow(10.0, kFirstDecade + static_cast<double>(i) / kPerDecade));
  }
  for (double x : exact_w) {
    if (std::isfinite(x) && x > 0.0) w.push_back(x);
  }
  std::sort(w.begin(), w.end());
  w.erase(std::unique(w.begin(), w.end()), w.end());
  return w;
}

std::vector<WorstDesign> ReflyWorstDesigns(const ResultsReader& store,
                                           const std::filesystem::path& results,
                                           const std::vector<GroupMargins>& groups) {
  std::vector<WorstDesign> out;
  std::optional<Campaign> campaign;
  std::string no_campaign;
  try {
    campaign = LoadCampaign(results / "campaign.toml");
    if (campaign->hash != store.campaign_hash()) {
      no_campaign =
          "campaign.toml is not the campaign of this store (its hash differs from "
          "the manifest's)";
      campaign.reset();
    }
  } catch (const std::exception& e) {
    no_campaign = std::string("campaign.toml could not be loaded to re-fly the run: ") + e.what();
  }
  for (const GroupMargins& g : groups) {
    if (g.worst_run < 0) continue;
    WorstDesign d;
    d.variant = g.variant;
    d.kappa = g.kappa;
    d.steps = g.steps;
    d.run_id = g.worst_run;
    d.t = g.worst_t;
    d.stored.fill(kNaN);
    d.disk_w.fill(kNaN);
    if (auto why = ReadStored(store, &d)) {
      d.reason = *why;
    } else if (!campaign) {
      d.reason = no_campaign;
    } else if (auto why = Refly(*campaign, &d)) {
      d.reason = *why;
    } else {
      d.drawn = true;
    }
    out.push_back(std::move(d));
  }
  return out;
}

}  // namespace icestab::report
