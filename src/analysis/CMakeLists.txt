# Analysis layer: envelopes, eigenvalue hulls, step tables. CGAL is linked PRIVATE to this one
# target (it adds -frounding-math to its users) and included in one translation unit (hull.cpp).
icestab_library(icestab_analysis
  SOURCES hull.cpp envelope.cpp margin_envelope.cpp step_table.cpp clouds.cpp comparison.cpp
  PUBLIC icestab_campaign
  PRIVATE CGAL::CGAL)
