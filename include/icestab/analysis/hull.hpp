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
