// SPDX-License-Identifier: GPL-3.0-or-later
#pragma once
// The flight the closed-loop benchmarks fly: the shipped Twin Otter trimmed at 1713 m and
// 57.303 m/s, its clean linearization there, and wing + tail ice of κ = 3 growing from 1 s to
// 100 s (the paper's Figs. 11–12).

#include "icestab/model/aircraft.hpp"
#include "icestab/model/dynamics.hpp"
#include "icestab/model/icing.hpp"
#include "icestab/model/trim.hpp"
#include "icestab/sim/open_loop.hpp"

namespace icestab::bench {

struct Flight {
  Aircraft ac = LoadAircraft(ICESTAB_SOURCE_DIR "/campaigns/aircraft/twin_otter.toml");
  TrimResult trim = Trim(ac, ac.aero, TrimOptions{});
  Linearization clean = [this] {
    Linearization l;
    Linearize(ac, ac.aero, trim.x, trim.u, &l);
    return l;
  }();
  IcingModel icing{ac, [] {
                     IcingSchedule s;
                     s.kappa = 3.0;
                     return s;
                   }()};
  FullState x0 = [this] {
    FullState x;
    x << trim.x, 0.0;
    return x;
  }();
};

}  // namespace icestab::bench
