// SPDX-License-Identifier: GPL-3.0-or-later
#include "icestab/analysis/hull.hpp"

#include <algorithm>
#include <random>

#include <gtest/gtest.h>

namespace icestab {
namespace {

using C = std::complex<double>;

// Signed area test: is p on or left of the directed edge a -> b?
double Cross(C a, C b, C p) {
  return (b.real() - a.real()) * (p.imag() - a.imag()) -
         (b.imag() - a.imag()) * (p.real() - a.real());
}

TEST(ConvexHull, SquareWithInteriorAndCollinearPoints) {
  const std::vector<C> pts = {{0, 0}, {1, 0}, {1, 1}, {0, 1}, {0.5, 0.5}, {0.5, 0}, {0.2, 0.7}};
  const std::vector<C> hull = ConvexHull(pts);
  ASSERT_EQ(hull.size(), 4u);
  EXPECT_EQ(hull[0], C(0, 0));  // lowest-leftmost first, counter-clockwise
  EXPECT_EQ(hull[1], C(1, 0));
  EXPECT_EQ(hull[2], C(1, 1));
  EXPECT_EQ(hull[3], C(0, 1));
}

TEST(ConvexHull, EveryPointInsideAndEveryVertexAnInputPoint) {
  std::mt19937_64 rng(12345);
  std::normal_distribution<double> n(0.0, 1.0);
  std::vector<C> pts;
  for (int i = 0; i < 2000; ++i) pts.emplace_back(-2.0 + 0.3 * n(rng), 3.0 * n(rng));
  // Complex-conjugate pairs, as eigenvalues come.
  const std::size_t m = pts.size();
  for (std::size_t i = 0; i < m; ++i) pts.push_back(std::conj(pts[i]));
  const std::vector<C> hull = ConvexHull(pts);
  ASSERT_GE(hull.size(), 3u);
  for (const C& v : hull) EXPECT_NE(std::find(pts.begin(), pts.end(), v), pts.end());
  for (const C& p : pts) {
    for (std::size_t i = 0; i < hull.size(); ++i) {
      EXPECT_GE(Cross(hull[i], hull[(i + 1) % hull.size()], p), -1e-12);
    }
  }
}

TEST(ConvexHull, NonFinitePointsAreSkipped) {
  const std::vector<C> pts = {{0, 0}, {1, 0}, {0, 1}, {std::nan(""), 0}, {1e308 * 10, 1}};
  EXPECT_EQ(ConvexHull(pts).size(), 3u);
}

TEST(AlphaShape, TheSamePointsInAnyOrderGiveTheSameEdgesAndArea) {
  // CGAL's iteration order depends on insertion and memory; the shape must not (the report's
  // alpha_shapes.csv is compared byte for byte across processes).
  std::mt19937 gen(7);
  std::normal_distribution<double> n(0.0, 1.0);
  std::vector<C> pts;
  for (int i = 0; i < 300; ++i) pts.emplace_back(n(gen), 0.3 * n(gen));
  const AlphaShape a = ComputeAlphaShape(pts);
  ASSERT_FALSE(a.edges.empty());
  for (int round = 0; round < 5; ++round) {
    std::shuffle(pts.begin(), pts.end(), gen);
    const AlphaShape b = ComputeAlphaShape(pts);
    // α is a circumradius CGAL computes from a face's vertices in their stored order: the
    // same to rounding, not to the bit, for another insertion order (the same input order
    // gives the same bits).
    EXPECT_NEAR(b.alpha, a.alpha, 1e-12 * a.alpha);
    EXPECT_EQ(b.area, a.area);
    EXPECT_EQ(b.edges, a.edges);
  }
  for (const auto& [p, q] : a.edges) {  // each edge from its lexicographically smaller end
    EXPECT_TRUE(p.real() < q.real() || (p.real() == q.real() && p.imag() < q.imag()));
  }
}

}  // namespace
}  // namespace icestab
