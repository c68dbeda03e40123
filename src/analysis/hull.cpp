// SPDX-License-Identifier: GPL-3.0-or-later
#include "icestab/analysis/hull.hpp"

#include <cmath>

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/convex_hull_2.h>

namespace icestab {

std::vector<std::complex<double>> ConvexHull(const std::vector<std::complex<double>>& points) {
  using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
  using Point = Kernel::Point_2;
  std::vector<Point> in;
  in.reserve(points.size());
  for (const std::complex<double>& z : points) {
    if (std::isfinite(z.real()) && std::isfinite(z.imag())) in.emplace_back(z.real(), z.imag());
  }
  std::vector<Point> hull;
  CGAL::convex_hull_2(in.begin(), in.end(), std::back_inserter(hull));
  std::vector<std::complex<double>> out;
  out.reserve(hull.size());
  for (const Point& p : hull) out.emplace_back(p.x(), p.y());
  return out;
}

}  // namespace icestab
