// SPDX-License-Identifier: GPL-3.0-or-later
// One closed-loop flight from C++ (docs/api.md): the paper's climb to 1800 m through ice
// growing to κ = 3, ARS-LQR redesigning every N = 3 steps (fig11_climb.toml's "full").
#include <cstdio>
#include <memory>

#include "icestab/model/aircraft.hpp"
#include "icestab/sim/flight.hpp"

int main() {
  using namespace icestab;
  FlightSpec flight;
  flight.aircraft =
      std::make_shared<const Aircraft>(LoadAircraft("campaigns/aircraft/twin_otter.toml"));
  flight.icing.kappa = 3.0;      // severity; grows from t = 1 s to 100 s (IcingSchedule)
  flight.loop.h_ref_m = 1800.0;  // climb from the 1713 m trim
  flight.loop.steps = 3;         // N: relinearize and redesign every 3 simulation steps
  flight.controller = ArsLqrSpec{};  // full structure, Table 8 cruise weights, Λ by Eq. 53

  const FlightResult r = Fly(flight);
  const ClosedLoopSummary& m = r.loop.summary;
  std::printf("status %.*s: J = %.6g, final h error %.3f m, %d redesigns, "
              "max frozen-time Re(lambda) = %.3g 1/s\n",
              static_cast<int>(ToString(r.status).size()), ToString(r.status).data(), m.cost_J,
              m.final_h_err_m, m.n_redesigns, m.max_cl_abscissa);
  return r.status == FlightStatus::kOk ? 0 : 1;
}
