// SPDX-License-Identifier: GPL-3.0-or-later
#pragma once
/// @file Convex hulls of eigenvalue clouds in the complex plane (CGAL, exact predicates).
/// The CGAL headers stay inside src/analysis/hull.cpp (they are slow to compile and add
/// -frounding-math to their users).

#include <complex>
#include <vector>

namespace icestab {

/// The convex hull of `points` (re, im), counter-clockwise from the lowest-leftmost vertex,
/// collinear points dropped. Every returned vertex is one of the input points (exactly, bit
/// for bit). Uses CGAL::convex_hull_2 with the exact-predicates kernel, so the result is
/// correct for any finite input; non-finite points are skipped. Allocates its result;
/// thread-safe.
std::vector<std::complex<double>> ConvexHull(const std::vector<std::complex<double>>& points);

}  // namespace icestab

namespace icestab {

/// The boundary of the 2D alpha shape of `points` (CGAL Alpha_shape_2, regularized) at the
/// smallest alpha for which the shape is one solid component (CGAL find_optimal_alpha(1)), as
/// boundary segments (pairs of input points), and its area. Empty for fewer than 3 distinct
/// points. Allocates; thread-safe.
struct AlphaShape {
  std::vector<std::pair<std::complex<double>, std::complex<double>>> edges;
  double alpha = 0.0;    ///< squared radius parameter used
  double area = 0.0;     ///< area of the shape's interior faces
};
AlphaShape ComputeAlphaShape(const std::vector<std::complex<double>>& points);

/// Area of a simple polygon given counter-clockwise (shoelace formula).
double PolygonArea(const std::vector<std::complex<double>>& polygon);

}  // namespace icestab
