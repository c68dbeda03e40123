// SPDX-License-Identifier: GPL-3.0-or-later
#pragma once
/// @file Dryden atmospheric turbulence (MIL-F-8785C §3.7; MIL-HDBK-1797 App. A): longitudinal
/// and vertical gusts u_g, w_g for the longitudinal model, from shaping filters on seeded white
/// noise, sampled exactly at the simulation step (docs/turbulence.md). DrydenTurbulence::Step()
/// does not allocate; one object belongs to one run (it is not thread-safe, but objects share
/// nothing, so runs in parallel each own theirs).

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>

#include "icestab/model/dynamics.hpp"

namespace icestab {

/// Turbulence intensity. The named levels are MIL-F-8785C's: light, moderate and severe, i.e.
/// W20 = 15 / 30 / 45 kt below 1000 ft and the 10⁻² / 10⁻³ / 10⁻⁵ probability-of-exceedance
/// curves of Fig. 7 above 2000 ft. kGivenSigma takes σ_w from DrydenOptions::sigma_mps.
enum class TurbulenceIntensity { kLight, kModerate, kSevere, kGivenSigma };

/// "light", "moderate", "severe", "sigma".
std::string_view ToString(TurbulenceIntensity intensity);
/// The inverse of ToString; nullopt for any other text.
std::optional<TurbulenceIntensity> ParseTurbulenceIntensity(std::string_view s);

/// Scale lengths and intensities of the Dryden model at one altitude (SI units).
struct DrydenScales {
  double length_u_m = 0.0;   ///< L_u, longitudinal scale length
  double length_w_m = 0.0;   ///< L_w, vertical scale length
  double sigma_u_mps = 0.0;  ///< σ_u, longitudinal gust standard deviation
  double sigma_w_mps = 0.0;  ///< σ_w, vertical gust standard deviation
};

/// L and σ at altitude h above ground (MIL-F-8785C Figs. 7, 10, 11; docs/turbulence.md):
///   h < 1000 ft:  L_w = h, L_u = h/(0.177 + 0.000823h)^1.2, σ_w = 0.1·W20,
///                 σ_u = σ_w/(0.177 + 0.000823h)^0.4            (h in ft, clamped to ≥ 10 ft)
///   h ≥ 2000 ft:  L_u = L_w = 1750 ft, σ_u = σ_w from the exceedance table at h
///   in between:   each of L_u, L_w, σ_u, σ_w linear in h between its 1000 ft and 2000 ft values.
/// With kGivenSigma, σ_w = sigma_mps and σ_u = σ_w times the ratio σ_u/σ_w of the named levels
/// at that altitude (1 from 1000 ft up).
/// @param altitude_m finite, ≥ 0; sigma_mps finite, ≥ 0 (read only with kGivenSigma).
/// @throws std::invalid_argument naming the value and what is allowed.
DrydenScales DrydenScalesAt(TurbulenceIntensity intensity, double altitude_m,
                            double sigma_mps = 0.0);

/// Everything a Dryden gust generator needs. The scales are frozen at construction: the flights
/// icestab flies stay within ~100 m and a few % of airspeed of their trim (docs/turbulence.md).
struct DrydenOptions {
  TurbulenceIntensity intensity = TurbulenceIntensity::kModerate;  ///< named level or σ
  double sigma_mps = 0.0;        ///< σ_w (m/s) when intensity = kGivenSigma; ≥ 0
  double altitude_m = 1713.0;    ///< above ground (m); sets L and σ; the paper's trim altitude
  double airspeed_mps = 57.303;  ///< V (m/s), > 0: turns the spatial scales into time constants
  double dt_s = 0.1;             ///< simulation step (s), > 0: the sampling of the gusts
  std::uint64_t seed = 0;        ///< white-noise seed: same seed, same gusts
  bool start_stationary = true;  ///< first state drawn from the stationary law (else at rest)

  /// Empty when valid, else every problem, each with the value given and what is allowed.
  std::string Validate() const;
};

// Gust (one sample of the air's velocity, body axes) is in model/dynamics.hpp, which takes it.

/// The Dryden gusts of one run, sampled at t_k = k·dt. Filters (MIL-F-8785C, T = L/V):
///   H_u(s) = σ_u·√(2L_u/(πV)) / (1 + T_u s)
///   H_w(s) = σ_w·√(L_w/(πV))·(1 + √3·T_w s) / (1 + T_w s)²
/// driven by unit white noise; one-sided spectra (rad/s, ∫₀^∞ Φ dω = σ²)
///   Φ_u(ω) = σ_u²·(2L_u/(πV)) / (1 + (L_u ω/V)²)
///   Φ_w(ω) = σ_w²·(L_w/(πV))·(1 + 3(L_w ω/V)²) / (1 + (L_w ω/V)²)².
/// Discretization: the exact discrete equivalent of each filter's state (transition e^{A·dt},
/// process noise covariance ∫₀^dt e^{Aτ}BB'e^{A'τ}dτ), so the samples have exactly the
/// continuous process's covariance at lags k·dt, for every dt.
class DrydenTurbulence {
 public:
  /// @throws std::invalid_argument when options.Validate() is not empty.
  explicit DrydenTurbulence(const DrydenOptions& options);

  /// The gust to apply over the step [t_k, t_k + dt) (held constant inside it, like the
  /// controls), then advances to t_{k+1}. The first call returns the gust at t = 0.
  /// No allocation.
  Gust Step();

  const DrydenScales& scales() const { return scales_; }
  const DrydenOptions& options() const { return options_; }
  /// k: the number of Step() calls so far.
  std::int64_t step_index() const { return step_; }

 private:
  double Normal();  // the next standard normal of this run's noise stream

  DrydenOptions options_;
  DrydenScales scales_;
  // u filter: x ← φ_u·x + g_u·n (exact AR(1) of the first-order Gauss–Markov process).
  double phi_u_ = 0.0, gain_u_ = 0.0, x_u_ = 0.0;
  // w filter: x ← Φ·x + G·n with Φ = e^{−a·dt}[[1, 0], [dt, 1]] and G = [[l11, 0], [l21, l22]]
  // the Cholesky factor of the process noise covariance; w_g = c1·x1 + c2·x2.
  double decay_w_ = 0.0, l11_ = 0.0, l21_ = 0.0, l22_ = 0.0, c1_ = 0.0, c2_ = 0.0;
  double x_w1_ = 0.0, x_w2_ = 0.0;
  std::uint64_t key_ = 0;      // the seed, mixed
  std::uint64_t counter_ = 0;  // index of the next uniform draw
  std::int64_t step_ = 0;
};

// AirRelativeVelocity and AirRelative (how a gust enters the aerodynamics) are in
// model/dynamics.hpp, whose LongitudinalDerivative uses them.

}  // namespace icestab
