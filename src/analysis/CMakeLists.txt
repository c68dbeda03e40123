# Analysis layer: envelopes, eigenvalue hulls, step tables. CGAL is linked PRIVATE to this one
# target (it adds -frounding-math to its users) and included in one translation unit.
icestab_library(icestab_analysis
  SOURCES hull.cpp
  PRIVATE CGAL::CGAL)
