// SPDX-License-Identifier: GPL-3.0-or-later
#include "icestab/model/turbulence.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numbers>
#include <stdexcept>
#include <string>
#include <unsupported/Eigen/AutoDiff>
#include <vector>

#include "support/alloc_counter.hpp"

namespace icestab {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kCruiseAltitudeM = 1713.0;  // the paper's trim (Table 5): 5620 ft
constexpr double kCruiseAirspeedMps = 57.303;
constexpr double kLowAltitudeM = 91.44;  // 300 ft: the low-altitude branch
// The scale formulas' numbers below were evaluated by hand from MIL-F-8785C's laws (not by the
// code under test); 1e-9 relative covers the printing of those hand values.
constexpr double kScaleTol = 1e-9;
// Per octave band, estimate against the analytic spectrum (issue 13's acceptance).
constexpr double kBandTol = 0.10;

DrydenOptions Options(TurbulenceIntensity intensity, double altitude_m, double dt_s,
                      std::uint64_t seed) {
  DrydenOptions o;
  o.intensity = intensity;
  o.altitude_m = altitude_m;
  o.airspeed_mps = kCruiseAirspeedMps;
  o.dt_s = dt_s;
  o.seed = seed;
  return o;
}

struct Realization {
  std::vector<double> u, w;
};

Realization Generate(const DrydenOptions& o, std::size_t n) {
  DrydenTurbulence t(o);
  Realization r;
  r.u.resize(n);
  r.w.resize(n);
  for (std::size_t k = 0; k < n; ++k) {
    const Gust g = t.Step();
    r.u[k] = g.u_mps;
    r.w[k] = g.w_mps;
  }
  return r;
}

// Mean squares of u_g and w_g over n steps, streamed (the long variance runs store nothing).
Gust MeanSquares(const DrydenOptions& o, std::size_t n) {
  DrydenTurbulence t(o);
  double su = 0.0, sw = 0.0;
  for (std::size_t k = 0; k < n; ++k) {
    const Gust g = t.Step();
    su += g.u_mps * g.u_mps;
    sw += g.w_mps * g.w_mps;
  }
  return {su / static_cast<double>(n), sw / static_cast<double>(n)};
}

// The Dryden spectra of MIL-F-8785C, one-sided in ω (rad/s): ∫₀^∞ Φ dω = σ².
double PhiU(const DrydenScales& s, double v, double omega) {
  const double l = s.length_u_m;
  return s.sigma_u_mps * s.sigma_u_mps * (2.0 * l / (kPi * v)) /
         (1.0 + (l * omega / v) * (l * omega / v));
}
double PhiW(const DrydenScales& s, double v, double omega) {
  const double l = s.length_w_m;
  const double x2 = (l * omega / v) * (l * omega / v);
  return s.sigma_w_mps * s.sigma_w_mps * (l / (kPi * v)) * (1.0 + 3.0 * x2) /
         ((1.0 + x2) * (1.0 + x2));
}

// Octave bands of DFT bins [2^j, 2^{j+1}) from bin 4 (Hann's main lobe is ±2 bins: the lowest
// bins are smeared by the window and by the segment mean) to bin M/8, i.e. ω_N/4: above it the
// aliased images of the ω⁻² tails add more than ~5 % to the sampled spectrum. At most
// kBinsPerBand evenly spaced bins per band keep the direct DFT cheap.
constexpr int kFirstBin = 4;
constexpr int kBinsPerBand = 16;
std::vector<std::vector<int>> OctaveBands(int segment) {
  std::vector<std::vector<int>> bands;
  for (int lo = kFirstBin; 2 * lo <= segment / 8; lo *= 2) {
    std::vector<int> bins;
    const int stride = std::max(1, lo / kBinsPerBand);
    for (int k = lo; k < 2 * lo; k += stride) bins.push_back(k);
    bands.push_back(bins);
  }
  return bands;
}

// Welch estimate at the given bins: Hann-windowed segments of `segment` samples with 50 %
// overlap, each bin's |DFT|² by Goertzel's recurrence (no FFT; the bins advance together so the
// recurrences run side by side), scaled to the one-sided spectrum in rad/s:
// Φ̂(ω_k) = dt/π·|X_k|²/Σw², ω_k = 2πk/(M·dt).
std::vector<double> Welch(const std::vector<double>& x, double dt, int segment,
                          const std::vector<int>& bins) {
  const std::size_t nb = bins.size();
  std::vector<double> window(segment), coeff(nb), s1(nb), s2(nb), power(nb, 0.0);
  double window_energy = 0.0;
  for (int n = 0; n < segment; ++n) {
    const double s = std::sin(kPi * n / segment);
    window[n] = s * s;
    window_energy += window[n] * window[n];
  }
  for (std::size_t b = 0; b < nb; ++b) coeff[b] = 2.0 * std::cos(2.0 * kPi * bins[b] / segment);
  int count = 0;
  for (std::size_t start = 0; start + segment <= x.size(); start += segment / 2, ++count) {
    std::fill(s1.begin(), s1.end(), 0.0);
    std::fill(s2.begin(), s2.end(), 0.0);
    for (int n = 0; n < segment; ++n) {
      const double xn = window[n] * x[start + n];
      for (std::size_t b = 0; b < nb; ++b) {
        const double s0 = xn + coeff[b] * s1[b] - s2[b];
        s2[b] = s1[b];
        s1[b] = s0;
      }
    }
    for (std::size_t b = 0; b < nb; ++b) {
      power[b] += s1[b] * s1[b] + s2[b] * s2[b] - coeff[b] * s1[b] * s2[b];
    }
  }
  for (double& p : power) p *= dt / (kPi * window_energy * count);
  return power;
}

// Per octave band: mean Welch estimate over the band's bins / mean analytic spectrum there.
template <typename Phi>
void ExpectBandsMatch(const std::vector<double>& x, double dt, int segment, Phi phi,
                      const char* what) {
  for (const std::vector<int>& band : OctaveBands(segment)) {
    const std::vector<double> est = Welch(x, dt, segment, band);
    double sum_est = 0.0, sum_ref = 0.0;
    for (std::size_t b = 0; b < band.size(); ++b) {
      sum_est += est[b];
      sum_ref += phi(2.0 * kPi * band[b] / (segment * dt));
    }
    const double ratio = sum_est / sum_ref;
    const double w_lo = 2.0 * kPi * band.front() / (segment * dt);
    std::printf("  %s band from %.4g rad/s (%zu bins): estimate/analytic = %.4f\n", what, w_lo,
                band.size(), ratio);
    EXPECT_NEAR(ratio, 1.0, kBandTol) << what << " octave band from " << w_lo << " rad/s";
  }
}

// Relative standard deviation of a sample variance of N = T_total/dt samples of a process with
// correlation ρ: √(2Σρ_k²/N) ≈ √(4∫₀^∞ρ²dτ / T_total). Dryden u: ρ = e^{−τ/T},
// ∫ρ² = T/2; Dryden w: ρ = (1 − τ/(2T))e^{−τ/T}, ∫ρ² = 5T/16. The tolerance is 4 of these.
double VarianceTolU(double t_corr_s, double total_s) {
  return 4.0 * std::sqrt(2.0 * t_corr_s / total_s);
}
double VarianceTolW(double t_corr_s, double total_s) {
  return 4.0 * std::sqrt(1.25 * t_corr_s / total_s);
}

TEST(DrydenScales, CruiseAltitudeUsesTheExceedanceTable) {
  // 1713 m = 5620.08 ft: between the table's 3750 ft and 7500 ft points (fraction 0.498688).
  const struct {
    TurbulenceIntensity intensity;
    double sigma_mps;  // (σ(3750) + 0.498688·(σ(7500) − σ(3750)))·0.3048
  } cases[] = {{TurbulenceIntensity::kLight, 2.14912},
               {TurbulenceIntensity::kModerate, 3.15488},
               {TurbulenceIntensity::kSevere, 7.1016}};
  for (const auto& c : cases) {
    const DrydenScales s = DrydenScalesAt(c.intensity, kCruiseAltitudeM);
    EXPECT_NEAR(s.length_u_m, 533.4, 533.4 * kScaleTol);  // 1750 ft
    EXPECT_NEAR(s.length_w_m, 533.4, 533.4 * kScaleTol);
    EXPECT_NEAR(s.sigma_u_mps, c.sigma_mps, c.sigma_mps * 1e-6) << ToString(c.intensity);
    EXPECT_NEAR(s.sigma_w_mps, c.sigma_mps, c.sigma_mps * 1e-6) << ToString(c.intensity);
  }
}

TEST(DrydenScales, LowAltitudeFollowsMilF8785CLaws) {
  // 500 ft, moderate (W20 = 30 kt): 0.177 + 0.000823·500 = 0.5885.
  const DrydenScales s = DrydenScalesAt(TurbulenceIntensity::kModerate, 152.4);
  EXPECT_NEAR(s.length_w_m, 152.4, 152.4 * kScaleTol);
  EXPECT_NEAR(s.length_u_m, 287.931517669529, 288.0 * kScaleTol);   // 500/0.5885^1.2 ft
  EXPECT_NEAR(s.sigma_w_mps, 1.5433333333333334, 1.5 * kScaleTol);  // 0.1·30 kt
  EXPECT_NEAR(s.sigma_u_mps, 1.9079243441801765, 1.9 * kScaleTol);  // σ_w/0.5885^0.4
}

TEST(DrydenScales, BelowTenFeetTheLawsAreHeldAtTenFeet) {
  const DrydenScales s = DrydenScalesAt(TurbulenceIntensity::kSevere, 0.0);
  EXPECT_NEAR(s.length_w_m, 3.048, 3.048 * kScaleTol);
  EXPECT_NEAR(s.length_u_m, 23.05480061160221, 23.0 * kScaleTol);
  EXPECT_NEAR(s.sigma_u_mps, 4.544294457370147, 4.5 * kScaleTol);  // 4.5 kt/0.18523^0.4
}

TEST(DrydenScales, TransitionInterpolatesBetween1000And2000Feet) {
  // 1500 ft, moderate: L halfway between 1000 and 1750 ft; σ halfway between 0.1·30 kt and
  // the table at 2000 ft (9.6 + 0.125·(10.6 − 9.6) ft/s).
  const DrydenScales s = DrydenScalesAt(TurbulenceIntensity::kModerate, 457.2);
  EXPECT_NEAR(s.length_u_m, 419.1, 419.1 * kScaleTol);
  EXPECT_NEAR(s.length_w_m, 419.1, 419.1 * kScaleTol);
  EXPECT_NEAR(s.sigma_u_mps, 2.253756666666667, 2.25 * kScaleTol);
  EXPECT_NEAR(s.sigma_w_mps, 2.253756666666667, 2.25 * kScaleTol);
}

TEST(DrydenScales, GivenSigmaKeepsTheAltitudeRatio) {
  const DrydenScales high = DrydenScalesAt(TurbulenceIntensity::kGivenSigma, kCruiseAltitudeM, 2.0);
  EXPECT_NEAR(high.sigma_w_mps, 2.0, 2.0 * kScaleTol);
  EXPECT_NEAR(high.sigma_u_mps, 2.0, 2.0 * kScaleTol);
  const DrydenScales low = DrydenScalesAt(TurbulenceIntensity::kGivenSigma, 152.4, 2.0);
  EXPECT_NEAR(low.sigma_w_mps, 2.0, 2.0 * kScaleTol);
  EXPECT_NEAR(low.sigma_u_mps, 2.0 * 1.9079243441801765 / 1.5433333333333334, 2.5 * kScaleTol);
}

TEST(DrydenScales, IntensityNamesRoundTrip) {
  for (const char* name : {"light", "moderate", "severe", "sigma"}) {
    const auto i = ParseTurbulenceIntensity(name);
    ASSERT_TRUE(i.has_value()) << name;
    EXPECT_EQ(ToString(*i), name);
  }
  EXPECT_FALSE(ParseTurbulenceIntensity("Moderate").has_value());
}

// Mean squares of n steps over σ², each within the tolerance its correlation time allows.
void ExpectVariancesMatch(const DrydenOptions& o, std::size_t n, const char* label) {
  const Gust ms = MeanSquares(o, n);
  const DrydenScales s = DrydenTurbulence(o).scales();
  const double total = static_cast<double>(n) * o.dt_s;
  const double ratio_u = ms.u_mps / (s.sigma_u_mps * s.sigma_u_mps);
  const double ratio_w = ms.w_mps / (s.sigma_w_mps * s.sigma_w_mps);
  std::printf("  %s: var(u)/σ_u² = %.4f, var(w)/σ_w² = %.4f\n", label, ratio_u, ratio_w);
  EXPECT_NEAR(ratio_u, 1.0, VarianceTolU(s.length_u_m / o.airspeed_mps, total));
  EXPECT_NEAR(ratio_w, 1.0, VarianceTolW(s.length_w_m / o.airspeed_mps, total));
}

TEST(DrydenTurbulence, CruiseVariancesAtTheSimulationStep) {
  constexpr double kDt = 0.1;
  constexpr std::size_t kN = 2'000'000;  // 200,000 s ≈ 21,000 correlation times
  const DrydenOptions o = Options(TurbulenceIntensity::kModerate, kCruiseAltitudeM, kDt, 11);
  ExpectVariancesMatch(o, kN, "cruise dt 0.1 s");
}

TEST(DrydenTurbulence, LowAltitudeVariancesAtASmallStep) {
  constexpr double kDt = 0.01;
  constexpr std::size_t kN = 10'000'000;  // 100,000 s
  const DrydenOptions o = Options(TurbulenceIntensity::kSevere, kLowAltitudeM, kDt, 12);
  ExpectVariancesMatch(o, kN, "300 ft dt 0.01 s");
}

TEST(DrydenTurbulence, VariancesHoldWhenTheStepIsNotSmallAgainstTheFilter) {
  // 50 ft: T_w = L_w/V = 0.27 s, T_u = 1.65 s, so dt = 0.1 s is 0.38·T_w: exact sampling keeps
  // σ² whatever dt/T is (an approximate discretization's variance depends on it). The
  // tolerance's integral of ρ² stands for its Riemann sum, within ~5 % at this dt/T.
  constexpr double kDt = 0.1;
  constexpr std::size_t kN = 1'000'000;  // 100,000 s
  const DrydenOptions o = Options(TurbulenceIntensity::kSevere, 15.24, kDt, 13);
  const Gust ms = MeanSquares(o, kN);
  const DrydenScales s = DrydenTurbulence(o).scales();
  const double total = kN * kDt;
  const double ratio_u = ms.u_mps / (s.sigma_u_mps * s.sigma_u_mps);
  const double ratio_w = ms.w_mps / (s.sigma_w_mps * s.sigma_w_mps);
  std::printf("  50 ft dt 0.1 s: var(u)/σ_u² = %.4f, var(w)/σ_w² = %.4f\n", ratio_u, ratio_w);
  EXPECT_NEAR(ratio_u, 1.0, VarianceTolU(s.length_u_m / o.airspeed_mps, total));
  EXPECT_NEAR(ratio_w, 1.0, VarianceTolW(s.length_w_m / o.airspeed_mps, total));
}

TEST(DrydenTurbulence, FirstGustIsDrawnFromTheStationaryLaw) {
  // Across 20,000 independent seeds the first sample has variance σ²; the relative standard
  // deviation of that estimate is √(2/20000) = 1 %, the tolerance 4 of it.
  constexpr int kSeeds = 20'000;
  double su = 0.0, sw = 0.0;
  DrydenScales s;
  for (int seed = 0; seed < kSeeds; ++seed) {
    DrydenTurbulence t(Options(TurbulenceIntensity::kLight, kCruiseAltitudeM, 0.1, seed));
    s = t.scales();
    const Gust g = t.Step();
    su += g.u_mps * g.u_mps;
    sw += g.w_mps * g.w_mps;
  }
  EXPECT_NEAR(su / kSeeds / (s.sigma_u_mps * s.sigma_u_mps), 1.0, 0.04);
  EXPECT_NEAR(sw / kSeeds / (s.sigma_w_mps * s.sigma_w_mps), 1.0, 0.04);
}

TEST(DrydenTurbulence, AtRestStartBeginsWithZeroGust) {
  DrydenOptions o = Options(TurbulenceIntensity::kModerate, kCruiseAltitudeM, 0.1, 3);
  o.start_stationary = false;
  DrydenTurbulence t(o);
  const Gust g0 = t.Step();
  EXPECT_EQ(g0.u_mps, 0.0);
  EXPECT_EQ(g0.w_mps, 0.0);
  const Gust g1 = t.Step();
  EXPECT_NE(g1.u_mps, 0.0);
  EXPECT_NE(g1.w_mps, 0.0);
}

// Both gust components of a long realization (`segments` segments' worth of samples) against
// the analytic Dryden spectra, octave band by octave band.
void ExpectSpectraMatch(const DrydenOptions& o, int segment, int segments) {
  const Realization r = Generate(o, segments * segment);
  const DrydenScales s = DrydenTurbulence(o).scales();
  const double v = o.airspeed_mps;
  ExpectBandsMatch(
      r.u, o.dt_s, segment, [&](double om) { return PhiU(s, v, om); }, "u_g");
  ExpectBandsMatch(
      r.w, o.dt_s, segment, [&](double om) { return PhiW(s, v, om); }, "w_g");
}

TEST(DrydenTurbulence, CruiseSpectraMatchDrydenPerOctaveBand) {
  // dt = 0.1 s: ω_N = 31.4 rad/s; segments of 4096 samples (409.6 s, Δω = 0.0153 rad/s, the
  // corner V/L = 0.107 rad/s at bin 7); bands from 0.061 to 7.85 rad/s. 400 segments'
  // worth of samples: the lowest band (4 bins, ~800 half-overlapping segments) has a
  // statistical scatter of ~2 %, well inside the 10 %.
  constexpr double kDt = 0.1;
  constexpr int kSegment = 4096;
  const DrydenOptions o = Options(TurbulenceIntensity::kModerate, kCruiseAltitudeM, kDt, 21);
  ExpectSpectraMatch(o, kSegment, 400);
}

TEST(DrydenTurbulence, LowAltitudeSpectraMatchDrydenAtASmallStep) {
  // dt = 0.01 s, 300 ft: corners V/L_u = 0.22 rad/s, V/L_w = 0.63 rad/s; segments of 16384
  // samples (163.84 s, Δω = 0.0383 rad/s, the u corner at bin 5.8 so that the window's
  // smoothing of the lowest band stays small); bands from 0.15 to 78.5 rad/s (ω_N/4).
  constexpr double kDt = 0.01;
  constexpr int kSegment = 16384;
  const DrydenOptions o = Options(TurbulenceIntensity::kSevere, kLowAltitudeM, kDt, 22);
  ExpectSpectraMatch(o, kSegment, 400);
}

TEST(DrydenTurbulence, SameSeedSameGusts) {
  const DrydenOptions o = Options(TurbulenceIntensity::kSevere, kCruiseAltitudeM, 0.1, 42);
  DrydenTurbulence a(o), b(o);
  for (int k = 0; k < 1000; ++k) {
    const Gust ga = a.Step();
    const Gust gb = b.Step();  // interleaved: the two objects share nothing
    ASSERT_EQ(ga.u_mps, gb.u_mps) << k;
    ASSERT_EQ(ga.w_mps, gb.w_mps) << k;
  }
}

TEST(DrydenTurbulence, DifferentSeedsDiffer) {
  DrydenTurbulence a(Options(TurbulenceIntensity::kSevere, kCruiseAltitudeM, 0.1, 42));
  DrydenTurbulence b(Options(TurbulenceIntensity::kSevere, kCruiseAltitudeM, 0.1, 43));
  int same = 0;
  for (int k = 0; k < 1000; ++k) {
    const Gust ga = a.Step();
    const Gust gb = b.Step();
    same += (ga.u_mps == gb.u_mps) + (ga.w_mps == gb.w_mps);
  }
  EXPECT_EQ(same, 0);
}

TEST(DrydenTurbulence, StepAllocatesNothing) {
  DrydenTurbulence t(Options(TurbulenceIntensity::kModerate, kCruiseAltitudeM, 0.1, 5));
  double sink = 0.0;
  const testing::AllocationScope scope;
  for (int k = 0; k < 10'000; ++k) sink += t.Step().w_mps;
  EXPECT_EQ(scope.count(), 0u);
  EXPECT_TRUE(std::isfinite(sink));
}

// The message of the std::invalid_argument that constructing from `o` throws ("" if none).
std::string ConstructionError(const DrydenOptions& o) {
  try {
    DrydenTurbulence t(o);
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return {};
}

void ExpectMentions(const std::string& message, const std::string& part) {
  EXPECT_NE(message.find(part), std::string::npos) << "'" << part << "' not in: " << message;
}

TEST(DrydenTurbulence, NegativeSigmaIsRejected) {
  DrydenOptions o = Options(TurbulenceIntensity::kGivenSigma, kCruiseAltitudeM, 0.1, 1);
  o.sigma_mps = -0.5;
  const std::string m = ConstructionError(o);
  ExpectMentions(m, "sigma_mps = -0.5");
  ExpectMentions(m, "allowed: finite, >= 0");
}

TEST(DrydenTurbulence, NonFiniteAltitudeIsRejected) {
  DrydenOptions o = Options(TurbulenceIntensity::kLight, kCruiseAltitudeM, 0.1, 1);
  o.altitude_m = std::numeric_limits<double>::quiet_NaN();
  const std::string m = ConstructionError(o);
  ExpectMentions(m, "altitude_m = nan");
  ExpectMentions(m, "allowed: finite, >= 0");
  EXPECT_THROW(DrydenScalesAt(TurbulenceIntensity::kLight, -1.0), std::invalid_argument);
}

TEST(DrydenTurbulence, NonPositiveAirspeedIsRejected) {
  for (double v : {0.0, -57.0}) {
    DrydenOptions o = Options(TurbulenceIntensity::kLight, kCruiseAltitudeM, 0.1, 1);
    o.airspeed_mps = v;
    const std::string m = ConstructionError(o);
    ExpectMentions(m, "airspeed_mps = ");
    ExpectMentions(m, "allowed: finite, > 0");
  }
}

TEST(DrydenTurbulence, NonPositiveStepIsRejected) {
  DrydenOptions o = Options(TurbulenceIntensity::kLight, kCruiseAltitudeM, 0.0, 1);
  ExpectMentions(ConstructionError(o), "dt_s = 0 is not allowed; allowed: finite, > 0");
  o.dt_s = -0.1;
  ExpectMentions(ConstructionError(o), "dt_s = -0.1");
}

TEST(DrydenTurbulence, AllProblemsAreReportedAtOnce) {
  DrydenOptions o = Options(TurbulenceIntensity::kGivenSigma, -3.0, -1.0, 1);
  o.sigma_mps = -1.0;
  o.airspeed_mps = 0.0;
  const std::string m = ConstructionError(o);
  for (const char* field : {"sigma_mps", "altitude_m", "airspeed_mps", "dt_s"}) {
    ExpectMentions(m, field);
  }
}

TEST(AirRelative, GustChangesAirspeedAndAngleOfAttack) {
  // Ground-relative (u, w) = (57, 2.5) m/s; a 1 m/s tail gust and a 1 m/s updraft (w_g < 0).
  const AirRelativeVelocity<double> a = AirRelative(57.0, 2.5, Gust{1.0, -1.0});
  EXPECT_DOUBLE_EQ(a.u_mps, 56.0);
  EXPECT_DOUBLE_EQ(a.w_mps, 3.5);
  EXPECT_DOUBLE_EQ(a.airspeed_mps, std::hypot(56.0, 3.5));
  EXPECT_DOUBLE_EQ(a.alpha_rad, std::atan(3.5 / 56.0));  // the updraft raises α
  const AirRelativeVelocity<double> calm = AirRelative(57.0, 2.5, Gust{});
  EXPECT_DOUBLE_EQ(calm.alpha_rad, std::atan2(2.5, 57.0));
}

TEST(AirRelative, DifferentiatesUnderAutomaticDifferentiation) {
  // ∂α/∂w = u_a/V_a² and ∂V/∂u = u_a/V_a, checked against the hand derivatives.
  using Ad = Eigen::AutoDiffScalar<Eigen::Vector2d>;
  const Ad u(57.0, 2, 0), w(2.5, 2, 1);
  const AirRelativeVelocity<Ad> a = AirRelative(u, w, Gust{1.0, -1.0});
  const double v2 = 56.0 * 56.0 + 3.5 * 3.5;
  EXPECT_NEAR(a.alpha_rad.derivatives()[1], 56.0 / v2, 1e-15);
  EXPECT_NEAR(a.alpha_rad.derivatives()[0], -3.5 / v2, 1e-15);
  EXPECT_NEAR(a.airspeed_mps.derivatives()[0], 56.0 / std::sqrt(v2), 1e-15);
}

}  // namespace
}  // namespace icestab
