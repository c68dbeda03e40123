// SPDX-License-Identifier: GPL-3.0-or-later
#include "icestab/analysis/clouds.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>

namespace icestab {
namespace {

struct HullAcc {
  std::vector<std::complex<double>> hull;
  std::vector<std::complex<double>> pending;
  std::uint64_t points = 0;
  void Add(std::complex<double> z) {
    pending.push_back(z);
    ++points;
    if (pending.size() >= 4096) Flush();
  }
  void Flush() {
    if (pending.empty()) return;
    pending.insert(pending.end(), hull.begin(), hull.end());
    hull = ConvexHull(pending);
    pending.clear();
  }
};

struct CloudAcc {
  HullAcc all;
  std::array<HullAcc, kCloudWindows> windows;
  std::vector<std::complex<double>> sample;
  std::uint64_t seen = 0, stride = 1;
  void Sample(std::complex<double> z) {
    if (seen++ % stride != 0) return;
    sample.push_back(z);
    if (sample.size() > kMaxCloudSample) {  // keep every other point, double the stride
      std::vector<std::complex<double>> half;
      for (std::size_t i = 0; i < sample.size(); i += 2) half.push_back(sample[i]);
      sample.swap(half);
      stride *= 2;
    }
  }
};

CloudHull Finish(HullAcc& acc, std::string window) {
  acc.Flush();
  CloudHull h;
  h.window = std::move(window);
  h.vertices = acc.hull;
  h.points = acc.points;
  h.least_damping = std::numeric_limits<double>::infinity();
  double right = -std::numeric_limits<double>::infinity();
  for (const std::complex<double>& v : h.vertices) {
    if (v.real() > right) {
      right = v.real();
      h.rightmost = v;
    }
    if (v.imag() > 0.0) {
      const double zeta = -v.real() / std::abs(v);
      if (zeta < h.least_damping) {
        h.least_damping = zeta;
        h.least_damped = v;
      }
    }
  }
  if (!std::isfinite(h.least_damping)) h.least_damping = std::numeric_limits<double>::quiet_NaN();
  return h;
}

}  // namespace

std::vector<GroupCloud> ComputeClouds(const ResultsReader& store, double t_end_s) {
  std::map<std::pair<GroupKey, bool>, CloudAcc> acc;
  const double width = t_end_s / kCloudWindows;
  for (const RunRow& row : store.runs()) {
    for (const FrozenEntry& f : store.Frozen(row.run_id)) {
      const int w = std::clamp(static_cast<int>(f.t / width), 0, kCloudWindows - 1);
      for (bool closed : {true, false}) {
        const auto& eig = closed ? f.eig_closed : f.eig_plant;
        if (eig.empty()) continue;
        CloudAcc& a = acc[{GroupKey{row.variant, row.kappa, row.steps, f.loop}, closed}];
        for (const std::complex<float>& e : eig) {
          const std::complex<double> z(e.real(), e.imag());
          a.all.Add(z);
          a.windows[w].Add(z);
          a.Sample(z);
        }
      }
    }
  }
  std::vector<GroupCloud> out;
  for (auto& [key, a] : acc) {
    GroupCloud g;
    g.key = key.first;
    g.closed = key.second;
    g.hulls.push_back(Finish(a.all, "all"));
    for (int w = 0; w < kCloudWindows; ++w) {
      char name[64];
      std::snprintf(name, sizeof name, "%g-%g", w * width, (w + 1) * width);
      if (a.windows[w].points > 0) g.hulls.push_back(Finish(a.windows[w], name));
    }
    g.sample = a.sample;
    g.hull_area = PolygonArea(g.hulls.front().vertices);
    g.alpha = ComputeAlphaShape(g.sample);
    g.far_from_convex = g.hull_area > 0.0 && g.alpha.area < 0.7 * g.hull_area;
    out.push_back(std::move(g));
  }
  return out;
}

bool IsStableRun(const RunRow& r) { return r.status == "ok" && r.min_certificate_margin > 0.0; }

std::vector<StabilityHull> ComputeStabilityMap(const std::vector<RunRow>& runs) {
  // Dimensions that vary at all in the store.
  std::array<bool, kNumIcDims> varies{};
  if (!runs.empty()) {
    for (const RunRow& r : runs) {
      for (int k = 0; k < kNumIcDims; ++k) varies[k] = varies[k] || r.delta[k] != runs[0].delta[k];
    }
  }
  std::map<std::tuple<std::string, double, int>, std::vector<const RunRow*>> groups;
  for (const RunRow& r : runs) groups[{r.variant, r.kappa, r.steps}].push_back(&r);
  std::vector<StabilityHull> out;
  for (const auto& [key, rows] : groups) {
    for (int x = 0; x < kNumIcDims; ++x) {
      for (int y = x + 1; y < kNumIcDims; ++y) {
        if (!varies[x] || !varies[y]) continue;
        StabilityHull h;
        std::tie(h.variant, h.kappa, h.steps) = key;
        h.x_dim = x;
        h.y_dim = y;
        std::vector<std::complex<double>> pts;
        for (const RunRow* r : rows) {
          ++h.total;
          if (!IsStableRun(*r)) continue;
          ++h.stable;
          pts.emplace_back(r->delta[x], r->delta[y]);
        }
        h.vertices = ConvexHull(pts);
        out.push_back(std::move(h));
      }
    }
  }
  return out;
}

}  // namespace icestab
