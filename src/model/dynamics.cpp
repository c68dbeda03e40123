// SPDX-License-Identifier: GPL-3.0-or-later
#include "icestab/model/dynamics.hpp"

#include <unsupported/Eigen/AutoDiff>

namespace icestab {

void Linearize(const Aircraft& ac, const AeroCoefficients& c, const StateVector& x,
               const ControlVector& u, Linearization* out) {
  Linearize(ac, c, x, u, Gust{}, out);
}

void Linearize(const Aircraft& ac, const AeroCoefficients& c, const StateVector& x,
               const ControlVector& u, const Gust& gust, Linearization* out) {
  constexpr int kN = kNumStates + kNumControls;
  using Derivatives = Eigen::Matrix<double, kN, 1>;
  using Dual = Eigen::AutoDiffScalar<Derivatives>;
  Eigen::Matrix<Dual, kNumStates, 1> xd;
  Eigen::Matrix<Dual, kNumControls, 1> ud;
  for (int i = 0; i < kNumStates; ++i) {
    xd[i] = Dual(x[i], kN, i);
  }
  for (int j = 0; j < kNumControls; ++j) {
    ud[j] = Dual(u[j], kN, kNumStates + j);
  }
  const Eigen::Matrix<Dual, kNumStates, 1> fd = LongitudinalDerivative<Dual>(ac, c, xd, ud, gust);
  for (int i = 0; i < kNumStates; ++i) {
    out->f[i] = fd[i].value();
    out->A.row(i) = fd[i].derivatives().head<kNumStates>().transpose();
    out->B.row(i) = fd[i].derivatives().tail<kNumControls>().transpose();
  }
}

}  // namespace icestab
