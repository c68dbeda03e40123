// SPDX-License-Identifier: GPL-3.0-or-later
#pragma once
/// @file Campaign files (docs/campaign-format.md) and their expansion into runs.
///
/// A campaign is the product initial conditions × κ values × relinearization steps N for each
/// variant (a variant is one fully described scenario; a file with [[scenario]] tables has one
/// variant per table, otherwise one). Every run has a stable id; its parameters follow from
/// (campaign, id) alone, and each initial condition's random draws come from its own stream
/// seeded from (campaign seed, IC index), so the same initial condition is paired across κ and
/// N and nothing depends on thread count, scheduling or resumption.

#include <array>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "icestab/campaign/dispersions.hpp"
#include "icestab/campaign/scenario.hpp"

namespace icestab {

/// One perturbed initial-condition dimension, drawn around the trim.
struct Perturbation {
  enum class Kind { kNone, kFixed, kUniform, kNormal, kTruncatedNormal };
  Kind kind = Kind::kNone;
  double value = 0.0;  ///< kFixed
  double min = 0.0;    ///< kUniform, kTruncatedNormal bounds
  double max = 0.0;
  double mean = 0.0;   ///< kNormal, kTruncatedNormal
  double sigma = 0.0;
};

struct InitialConditionSpec {
  int count = 1;
  std::array<Perturbation, kNumIcDims> dims{};
  bool third_is_w = false;           ///< the third dimension perturbs w (m/s) instead of α
  std::vector<IcDelta> explicit_list;  ///< when not empty: the ICs, count = its size
};

enum class FrozenRecording { kAll, kAbscissa, kNone };

struct RecordSpec {
  FrozenRecording frozen = FrozenRecording::kAll;
  /// Time series of the runs with id < timeseries_runs (-1: all runs).
  std::int64_t timeseries_runs = 0;
  /// And of every run whose initial-condition index is < timeseries_ics.
  std::int64_t timeseries_ics = 0;
};

struct CampaignVariant {
  FlightSpec scenario;        ///< κ and N in it are those of the first run; runs override them
  std::vector<double> kappas;
  std::vector<int> steps;
  /// [plant.dispersions]: each initial condition draws its plant from these (paired).
  DispersionSpec dispersions;
};

/// The most runs a campaign may have (docs/campaign-format.md, "Run count"): 10⁹, so that run
/// ids, initial-condition and κ indices and the engine's per-run bookkeeping (1 byte a run)
/// stay far inside their types; LoadCampaign refuses a larger product as bad input.
inline constexpr std::int64_t kMaxRunCount = 1'000'000'000;

struct Campaign {
  std::filesystem::path path;
  std::string text;            ///< the file as read (copied into the manifest)
  std::uint64_t hash = 0;      ///< FNV-1a 64 of `text` (resume refuses a changed file)
  std::string name;
  std::string description;
  std::uint64_t seed = 1;
  std::vector<CampaignVariant> variants;
  InitialConditionSpec initial_conditions;
  RecordSpec record;
  std::filesystem::path output;  ///< default output folder
  std::vector<std::int64_t> variant_offsets;  ///< first run id of each variant
  std::int64_t run_count = 0;

  /// κ values × N values × initial conditions of variant v. Throws std::overflow_error when
  /// the product exceeds INT64_MAX (never for a campaign LoadCampaign returned: ≤ kMaxRunCount).
  std::int64_t RunsOfVariant(int v) const;
};

/// Parameters of one run, derived from (campaign, id).
struct RunSpec {
  std::int64_t id = 0;
  int variant = 0;
  int kappa_index = 0;
  int steps_index = 0;
  int ic_index = 0;
  double kappa = 0.0;
  int steps = 0;
  IcDelta delta{};  ///< the IC perturbation (SI units, radians)
};

/// Loads and validates a campaign (or scenario) file: every problem is reported at once with
/// file:line:column, the key, the value and what is allowed (InputError), before any run.
Campaign LoadCampaign(const std::filesystem::path& path);

/// The run with this id. @pre 0 ≤ id < run_count.
RunSpec DescribeRun(const Campaign& c, std::int64_t id);

/// The perturbation of initial condition `ic` (its own random streams).
IcDelta DrawInitialCondition(const Campaign& c, int ic);

/// The flight of one run: the variant's, with the run's κ, N and initial condition.
FlightSpec FlightForRun(const Campaign& c, const RunSpec& run);

/// Sets the flight's plant dispersion and noise seed to initial condition `ic`'s draws
/// (DrawDispersion, NoiseSeed): the same in every variant, κ and N.
void ApplyPlantDraws(const Campaign& c, int variant, int ic, FlightSpec* flight);

/// FNV-1a 64-bit hash (change detection, not cryptographic).
std::uint64_t Fnv1a64(std::string_view text);

}  // namespace icestab
