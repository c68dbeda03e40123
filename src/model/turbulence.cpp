// SPDX-License-Identifier: GPL-3.0-or-later
#include "icestab/model/turbulence.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>
#include <stdexcept>

#include "icestab/common/text.hpp"

namespace icestab {
namespace {

constexpr double kFtToM = 0.3048;                 // international foot, exact
constexpr double kKnotToMps = 1852.0 / 3600.0;    // international knot, exact
constexpr double kLowAltitudeTopFt = 1000.0;      // MIL-F-8785C: low-altitude model below 1000 ft
constexpr double kHighAltitudeBottomFt = 2000.0;  // medium/high-altitude model from 2000 ft
constexpr double kMinAltitudeFt = 10.0;  // the low-altitude laws hold from 10 ft (MIL-F-8785C)
constexpr double kHighAltitudeScaleFt = 1750.0;  // Dryden L_u = L_w above 2000 ft (8785C form)

// W20, the wind speed at 20 ft, of the named levels (MIL-F-8785C Fig. 11; MIL-HDBK-1797 Fig. 263).
double W20Knots(TurbulenceIntensity intensity) {
  switch (intensity) {
    case TurbulenceIntensity::kLight:
      return 15.0;
    case TurbulenceIntensity::kModerate:
      return 30.0;
    case TurbulenceIntensity::kSevere:
      return 45.0;
    case TurbulenceIntensity::kGivenSigma:
      break;
  }
  return 0.0;
}

// MIL-F-8785C Fig. 7 (p. 49), σ (ft/s) against altitude (ft) on the probability-of-exceedance
// curves 10⁻² (light), 10⁻³ (moderate) and 10⁻⁵ (severe), as digitized in JSBSim's FGWinds
// (POE_Table rows 3, 4, 6) and MATLAB's Dryden blocks.
constexpr std::array<double, 12> kTableAltitudeFt = {500.0,   1750.0,  3750.0,  7500.0,
                                                     15000.0, 25000.0, 35000.0, 45000.0,
                                                     55000.0, 65000.0, 75000.0, 80000.0};
constexpr std::array<double, 12> kLightSigmaFps = {6.6, 6.9, 7.4, 6.7, 4.6, 2.7,
                                                   0.4, 0.0, 0.0, 0.0, 0.0, 0.0};
constexpr std::array<double, 12> kModerateSigmaFps = {8.6, 9.6, 10.6, 10.1, 8.0, 6.6,
                                                      5.0, 4.2, 2.7,  0.0,  0.0, 0.0};
constexpr std::array<double, 12> kSevereSigmaFps = {15.6, 17.6, 23.0, 23.6, 22.1, 20.0,
                                                    16.0, 15.1, 12.1, 7.9,  6.2,  5.1};

// Linear interpolation in the exceedance table, constant beyond its ends.
double TableSigmaFps(const std::array<double, 12>& sigma, double h_ft) {
  if (h_ft <= kTableAltitudeFt.front()) return sigma.front();
  for (std::size_t i = 1; i < kTableAltitudeFt.size(); ++i) {
    if (h_ft <= kTableAltitudeFt[i]) {
      const double f =
          (h_ft - kTableAltitudeFt[i - 1]) / (kTableAltitudeFt[i] - kTableAltitudeFt[i - 1]);
      return sigma[i - 1] + f * (sigma[i] - sigma[i - 1]);
    }
  }
  return sigma.back();
}

// Scale lengths (ft) and intensities (ft/s).
struct ScalesFt {
  double lu, lw, su, sw;
};

// Low-altitude model (h in [10, 1000] ft), MIL-F-8785C Figs. 10–11.
ScalesFt LowAltitude(double h_ft, double sigma_w_fps) {
  const double b = 0.177 + 0.000823 * h_ft;
  const double sw = sigma_w_fps;
  return {h_ft / std::pow(b, 1.2), h_ft, sw / std::pow(b, 0.4), sw};
}

// Medium/high-altitude model (h ≥ 2000 ft): isotropic, σ_u = σ_w.
ScalesFt HighAltitude(double sigma_fps) {
  return {kHighAltitudeScaleFt, kHighAltitudeScaleFt, sigma_fps, sigma_fps};
}

double HighAltitudeSigmaFps(TurbulenceIntensity intensity, double h_ft) {
  switch (intensity) {
    case TurbulenceIntensity::kLight:
      return TableSigmaFps(kLightSigmaFps, h_ft);
    case TurbulenceIntensity::kModerate:
      return TableSigmaFps(kModerateSigmaFps, h_ft);
    case TurbulenceIntensity::kSevere:
      return TableSigmaFps(kSevereSigmaFps, h_ft);
    case TurbulenceIntensity::kGivenSigma:
      break;
  }
  return 0.0;
}

ScalesFt Blend(const ScalesFt& a, const ScalesFt& b, double f) {
  auto mix = [f](double x, double y) { return x + f * (y - x); };
  return {mix(a.lu, b.lu), mix(a.lw, b.lw), mix(a.su, b.su), mix(a.sw, b.sw)};
}

// 1 − e^{−x}·Σ_{k=0}^{n} x^k/k!  (x ≥ 0): the regularized lower incomplete gamma P(n+1, x),
// by its series e^{−x}·Σ_{k>n} x^k/k! for small x, where the direct form cancels.
double GammaTail(int n, double x) {
  double term = 1.0;  // x^k/k!
  double head = 1.0;  // Σ_{k≤n}
  for (int k = 1; k <= n; ++k) {
    term *= x / k;
    head += term;
  }
  if (x >= 1.0) return 1.0 - std::exp(-x) * head;
  double tail = 0.0;
  for (int k = n + 1; k < n + 40; ++k) {
    term *= x / k;
    tail += term;
    if (term < 1e-17 * tail) break;
  }
  return std::exp(-x) * tail;
}

// SplitMix64's output function (Steele, Lea, Flood 2014): a bijective 64-bit mix, used as the
// hash of the counter-based noise generator (the campaign layer's Rng is out of this layer's
// reach, and a counter-based stream needs no state beyond its index).
std::uint64_t SplitMix64Mix(std::uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

std::string Problem(std::string_view field, double value, std::string_view allowed) {
  return std::string(field) + " = " + FormatExact(value) +
         " is not allowed; allowed: " + std::string(allowed);
}

}  // namespace

std::string_view ToString(TurbulenceIntensity intensity) {
  switch (intensity) {
    case TurbulenceIntensity::kLight:
      return "light";
    case TurbulenceIntensity::kModerate:
      return "moderate";
    case TurbulenceIntensity::kSevere:
      return "severe";
    case TurbulenceIntensity::kGivenSigma:
      return "sigma";
  }
  return "?";
}

std::optional<TurbulenceIntensity> ParseTurbulenceIntensity(std::string_view s) {
  for (TurbulenceIntensity i : {TurbulenceIntensity::kLight, TurbulenceIntensity::kModerate,
                                TurbulenceIntensity::kSevere, TurbulenceIntensity::kGivenSigma}) {
    if (ToString(i) == s) return i;
  }
  return std::nullopt;
}

DrydenScales DrydenScalesAt(TurbulenceIntensity intensity, double altitude_m, double sigma_mps) {
  if (!std::isfinite(altitude_m) || altitude_m < 0.0) {
    throw std::invalid_argument("Dryden turbulence: " +
                                Problem("altitude_m", altitude_m, "finite, >= 0 (m above ground)"));
  }
  const bool given = intensity == TurbulenceIntensity::kGivenSigma;
  if (given && (!std::isfinite(sigma_mps) || sigma_mps < 0.0)) {
    throw std::invalid_argument("Dryden turbulence: " +
                                Problem("sigma_mps", sigma_mps, "finite, >= 0 (m/s)"));
  }
  const double h_ft = std::max(altitude_m / kFtToM, kMinAltitudeFt);
  // σ_w of the low-altitude model; with a given σ it is σ_w at every altitude.
  const double low_sw_fps =
      given ? sigma_mps / kFtToM : 0.1 * W20Knots(intensity) * kKnotToMps / kFtToM;
  auto high_sigma = [&](double h) {
    return given ? sigma_mps / kFtToM : HighAltitudeSigmaFps(intensity, h);
  };
  ScalesFt s;
  if (h_ft < kLowAltitudeTopFt) {
    s = LowAltitude(h_ft, low_sw_fps);
  } else if (h_ft >= kHighAltitudeBottomFt) {
    s = HighAltitude(high_sigma(h_ft));
  } else {
    const double f = (h_ft - kLowAltitudeTopFt) / (kHighAltitudeBottomFt - kLowAltitudeTopFt);
    s = Blend(LowAltitude(kLowAltitudeTopFt, low_sw_fps),
              HighAltitude(high_sigma(kHighAltitudeBottomFt)), f);
  }
  return {s.lu * kFtToM, s.lw * kFtToM, s.su * kFtToM, s.sw * kFtToM};
}

std::string DrydenOptions::Validate() const {
  std::string problems;
  auto add = [&](std::string p) { problems += (problems.empty() ? "" : "; ") + p; };
  if (intensity == TurbulenceIntensity::kGivenSigma &&
      !(std::isfinite(sigma_mps) && sigma_mps >= 0.0)) {
    add(Problem("sigma_mps", sigma_mps, "finite, >= 0 (m/s)"));
  }
  if (!(std::isfinite(altitude_m) && altitude_m >= 0.0)) {
    add(Problem("altitude_m", altitude_m, "finite, >= 0 (m above ground)"));
  }
  if (!(std::isfinite(airspeed_mps) && airspeed_mps > 0.0)) {
    add(Problem("airspeed_mps", airspeed_mps, "finite, > 0 (m/s)"));
  }
  if (!(std::isfinite(dt_s) && dt_s > 0.0)) add(Problem("dt_s", dt_s, "finite, > 0 (s)"));
  return problems;
}

DrydenTurbulence::DrydenTurbulence(const DrydenOptions& options) : options_(options) {
  if (std::string problems = options.Validate(); !problems.empty()) {
    throw std::invalid_argument("Dryden turbulence: " + problems);
  }
  scales_ = DrydenScalesAt(options.intensity, options.altitude_m, options.sigma_mps);
  const double v = options.airspeed_mps;
  const double dt = options.dt_s;
  key_ = SplitMix64Mix(options.seed ^ 0xD1B54A32D192ED03ull);

  // u: first-order Gauss–Markov with time constant T_u = L_u/V; exact AR(1):
  // x_{k+1} = e^{−dt/T}x_k + σ_u·√(1 − e^{−2dt/T})·n_k has variance σ_u² and lag correlation
  // e^{−|τ|/T} at every multiple of dt.
  const double a_u = v / scales_.length_u_m;
  phi_u_ = std::exp(-a_u * dt);
  gain_u_ = scales_.sigma_u_mps * std::sqrt(-std::expm1(-2.0 * a_u * dt));

  // w: states ẋ1 = −a·x1 + n, ẋ2 = −a·x2 + x1 (a = V/L_w, n unit-intensity white noise), so
  // X2 = N/(s+a)² and w_g = σ_w·√T·(√3·a·x1 + (1 − √3)·a²·x2) realizes H_w (docs/turbulence.md).
  // Process noise covariance over dt: Q = ∫₀^dt e^{−2aτ}[[1, τ], [τ, τ²]] dτ,
  // Q_ij = (i+j)!/(2a)^{i+j+1}·P(i+j+1, 2a·dt), i, j ∈ {0, 1}.
  const double a = v / scales_.length_w_m;
  const double x = 2.0 * a * dt;
  const double q11 = GammaTail(0, x) / (2.0 * a);
  const double q12 = GammaTail(1, x) / (4.0 * a * a);
  const double q22 = GammaTail(2, x) / (4.0 * a * a * a);
  decay_w_ = std::exp(-a * dt);
  l11_ = std::sqrt(q11);
  l21_ = q12 / l11_;
  l22_ = std::sqrt(std::max(q22 - l21_ * l21_, 0.0));
  const double k = scales_.sigma_w_mps * std::sqrt(1.0 / a);
  c1_ = k * std::sqrt(3.0) * a;
  c2_ = k * (1.0 - std::sqrt(3.0)) * a * a;

  if (options.start_stationary) {
    // Stationary covariance P = Q(dt → ∞) = [[1/(2a), 1/(4a²)], [1/(4a²), 1/(4a³)]]:
    // its Cholesky factor is [[√(1/(2a)), 0], [√(1/(2a))/(2a), √(1/(8a³))]].
    x_u_ = scales_.sigma_u_mps * Normal();
    const double p11 = std::sqrt(0.5 / a);
    const double n1 = Normal();
    const double n2 = Normal();
    x_w1_ = p11 * n1;
    x_w2_ = p11 / (2.0 * a) * n1 + std::sqrt(0.125 / (a * a * a)) * n2;
  }
}

Gust DrydenTurbulence::Step() {
  const Gust g{x_u_, c1_ * x_w1_ + c2_ * x_w2_};
  x_u_ = phi_u_ * x_u_ + gain_u_ * Normal();
  const double n1 = Normal();
  const double n2 = Normal();
  const double dt = options_.dt_s;
  // Φ = e^{−a·dt}[[1, 0], [dt, 1]]; both states updated from the old x1.
  const double x1 = decay_w_ * x_w1_;
  x_w2_ = decay_w_ * (dt * x_w1_ + x_w2_) + l21_ * n1 + l22_ * n2;
  x_w1_ = x1 + l11_ * n1;
  ++step_;
  return g;
}

double DrydenTurbulence::Normal() {
  // Counter-based: uniform i is a hash of (seed, i), so draw i does not depend on any other
  // state; Box–Muller (cosine branch) on two uniforms.
  auto uniform = [this] {
    const std::uint64_t bits = SplitMix64Mix(key_ ^ SplitMix64Mix(counter_++));
    return static_cast<double>(bits >> 11) * 0x1.0p-53;  // [0, 1), 53 bits
  };
  const double u1 = 1.0 - uniform();  // (0, 1]
  const double u2 = uniform();
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * std::numbers::pi * u2);
}

}  // namespace icestab
