// SPDX-License-Identifier: GPL-3.0-or-later
// The one translation unit that includes CGAL (slow to compile; -frounding-math stays here).
#include "icestab/analysis/hull.hpp"

#include <algorithm>

#include <cmath>

#include <CGAL/Alpha_shape_2.h>
#include <CGAL/Alpha_shape_face_base_2.h>
#include <CGAL/Alpha_shape_vertex_base_2.h>
#include <CGAL/Delaunay_triangulation_2.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/convex_hull_2.h>

namespace icestab {
namespace {
using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using Point = Kernel::Point_2;
}  // namespace

std::vector<std::complex<double>> ConvexHull(const std::vector<std::complex<double>>& points) {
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

double PolygonArea(const std::vector<std::complex<double>>& polygon) {
  double a = 0.0;
  for (std::size_t i = 0; i < polygon.size(); ++i) {
    const std::complex<double>& p = polygon[i];
    const std::complex<double>& q = polygon[(i + 1) % polygon.size()];
    a += p.real() * q.imag() - q.real() * p.imag();
  }
  return 0.5 * a;
}

AlphaShape ComputeAlphaShape(const std::vector<std::complex<double>>& points) {
  using Vb = CGAL::Alpha_shape_vertex_base_2<Kernel>;
  using Fb = CGAL::Alpha_shape_face_base_2<Kernel>;
  using Tds = CGAL::Triangulation_data_structure_2<Vb, Fb>;
  using Triangulation = CGAL::Delaunay_triangulation_2<Kernel, Tds>;
  using Shape = CGAL::Alpha_shape_2<Triangulation>;
  AlphaShape out;
  std::vector<Point> in;
  for (const std::complex<double>& z : points) {
    if (std::isfinite(z.real()) && std::isfinite(z.imag())) in.emplace_back(z.real(), z.imag());
  }
  if (in.size() < 3) return out;
  Shape shape(in.begin(), in.end(), 0.0, Shape::REGULARIZED);
  if (shape.number_of_alphas() == 0) return out;
  const auto opt = shape.find_optimal_alpha(1);
  if (opt == shape.alpha_end()) return out;
  shape.set_alpha(*opt);
  out.alpha = *opt;
  // CGAL iterates edges and faces in an order that depends on memory addresses: each edge is
  // written from its lexicographically smaller end, the edges are sorted, and the face areas
  // are summed in sorted order, so that the same points give the same bytes in every process.
  auto less = [](std::complex<double> a, std::complex<double> b) {
    return a.real() != b.real() ? a.real() < b.real() : a.imag() < b.imag();
  };
  for (auto e = shape.alpha_shape_edges_begin(); e != shape.alpha_shape_edges_end(); ++e) {
    const auto seg = shape.segment(*e);
    std::complex<double> a(seg.source().x(), seg.source().y());
    std::complex<double> b(seg.target().x(), seg.target().y());
    if (less(b, a)) std::swap(a, b);
    out.edges.emplace_back(a, b);
  }
  std::sort(out.edges.begin(), out.edges.end(), [&](const auto& p, const auto& q) {
    return less(p.first, q.first) || (p.first == q.first && less(p.second, q.second));
  });
  std::vector<double> areas;
  for (auto f = shape.finite_faces_begin(); f != shape.finite_faces_end(); ++f) {
    if (shape.classify(f) != Shape::INTERIOR) continue;
    areas.push_back(std::abs(shape.triangle(f).area()));
  }
  std::sort(areas.begin(), areas.end());
  for (double a : areas) out.area += a;
  return out;
}

}  // namespace icestab
