// SPDX-License-Identifier: GPL-3.0-or-later
#include "icestab/report/report.hpp"

#include <algorithm>
#include <cmath>
#include <map>
#include <optional>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "figures.hpp"
#include "icestab/campaign/results_store.hpp"
#include "icestab/common/io.hpp"
#include "icestab/common/json.hpp"
#include "icestab/common/text.hpp"
#include "ltv_summary.hpp"
#include "report_tables.hpp"
#include "table.hpp"
#include "true_loop.hpp"
#include "worst_design.hpp"

namespace icestab {
namespace {

namespace fs = std::filesystem;
using report::Fixed;
using report::HtmlEscape;
using report::Table;

// Everything the report shows, computed once from the store.
struct Analyses {
  std::vector<GroupEnvelope> envelopes;
  std::vector<RunRow> lqr_runs;  ///< the step table and stability map are about ARS-LQR designs
  StepTable steps;
  ControllerComparison comparison;
  /// Runs whose optimal-cost bound lies above their J (a bug, named at the top of the report;
  /// empty, and the report as it was, otherwise).
  std::vector<std::int64_t> bound_above_run;
  std::vector<GroupCloud> clouds;
  std::vector<StabilityHull> stability;
  std::map<std::string, int> statuses;
  std::set<std::string> no_frozen;  ///< variants without frozen-time designs (AN-NDI, LTV-MPC)
  /// The plant apart from the design model (true_loop.hpp): set only when some run's true
  /// loop differs from its believed one, so that other stores' reports stay as they were.
  bool has_true_loop = false;
  std::vector<GroupEnvelope> true_envelopes;
  std::vector<GroupCloud> true_clouds;
  std::vector<report::TrueBesideBelieved> true_beside_believed;
  report::DesignModelComparison design_models;
  /// The robustness margins (margins_summary.hpp): set only when some frozen record has a
  /// margins section, so that other stores' reports stay as they were.
  bool has_margins = false;
  std::vector<report::GroupMargins> margins;
  std::vector<GroupMarginEnvelope> margin_envelopes;
  std::vector<report::WorstDesign> worst_designs;  ///< re-flown (worst_design.hpp)
  /// The time-varying closed loop (ltv_summary.hpp): set only when some run has the analysis,
  /// so that other stores' reports stay as they were.
  bool has_ltv = false;
  report::LtvComparison ltv;
  /// report.require_ltv_certificate of the store's campaign.toml.
  bool require_ltv_certificate = false;
  /// The envelopes of ln σ_max(Φ(t + W, t)) over window start time (with has_ltv): empty for a
  /// store written before the window series were kept (ltv_windows_absent then).
  std::vector<GroupLtvWindowEnvelope> ltv_windows;
  bool ltv_windows_absent = false;
  std::string ltv_window_settings;  ///< "W = 10 s, every 1 s" from the manifest's variants
};

// The window length and stride of the manifest's variants with the analysis, as text.
std::string LtvWindowSettings(const nlohmann::json& variants) {
  std::set<std::pair<double, double>> seen;
  std::string out;
  if (!variants.is_array()) return out;
  for (const nlohmann::json& v : variants) {
    const nlohmann::json a = v.value("analysis", nlohmann::json::object());
    if (!a.is_object() || !a.value("ltv", false)) continue;
    const double w = a.value("ltv_window_s", std::nan("")), s = a.value("ltv_window_stride_s", std::nan(""));
    if (!seen.insert({w, s}).second) continue;
    out += (out.empty() ? "" : "; ") + std::string("W = ") + report::Fixed(w, 6) + " s, a window every " +
           report::Fixed(s, 6) + " s";
  }
  return out;
}

Analyses Analyse(const ResultsReader& store, const fs::path& results, double step_tolerance) {
  Analyses a;
  a.envelopes = ComputeEnvelopes(store);
  for (const RunRow& r : store.runs()) {
    if (r.controller == "ars_lqr") a.lqr_runs.push_back(r);
    if (r.controller == "an_ndi" || r.controller == "ltv_mpc") a.no_frozen.insert(r.variant);
    ++a.statuses[r.status];
  }
  a.require_ltv_certificate = report::RequiresLtvCertificate(results);
  a.steps =
      ComputeStepTable(a.lqr_runs, ReadTimings(results), step_tolerance, a.require_ltv_certificate);
  a.has_ltv = report::HasLtv(a.lqr_runs);
  if (a.has_ltv) {
    a.ltv = report::CompareLtv(a.lqr_runs);
    a.ltv_windows = ComputeLtvWindowEnvelopes(store);
    a.ltv_windows_absent = a.ltv_windows.empty();
  }
  a.comparison = CompareControllers(store.runs());
  a.bound_above_run = RunsWithBoundAboveJ(store.runs());
  // The run length, for the cloud time windows: the last frozen time plus one redesign interval.
  double t_end = 0.0;
  for (const GroupEnvelope& g : a.envelopes) {
    const std::size_t n = g.rows.size();
    if (n >= 2) t_end = std::max(t_end, 2 * g.rows[n - 1].t - g.rows[n - 2].t);
  }
  a.clouds = ComputeClouds(store, t_end > 0 ? t_end : 1.0);
  a.stability = ComputeStabilityMap(a.lqr_runs);
  const nlohmann::json variants =
      ReadJsonFile(results / "manifest.json").value("variants", nlohmann::json());
  a.design_models = report::CompareDesignModels(store.runs(), variants);
  if (a.has_ltv) a.ltv_window_settings = LtvWindowSettings(variants);
  a.has_margins = report::HasMargins(store, a.lqr_runs);
  if (a.has_margins) {
    a.margins = report::SummarizeMargins(store, a.lqr_runs);
    a.margin_envelopes = ComputeMarginEnvelopes(store);
    a.worst_designs = report::ReflyWorstDesigns(store, results, a.margins);
  }
  a.has_true_loop = report::HasTrueLoop(a.lqr_runs);
  if (!a.has_true_loop) return a;
  const ResultsReader true_store = store.TrueLoop();
  a.true_envelopes = ComputeEnvelopes(true_store);
  a.true_clouds = ComputeClouds(true_store, t_end > 0 ? t_end : 1.0);
  a.true_beside_believed = report::CompareTrueLoop(a.lqr_runs);
  return a;
}

std::string KappaLabel(double k) { return std::isnan(k) ? "all" : FormatExact(k); }

// Writes `tables` into `out` when `applies`, else removes them (left by an earlier report).
void WriteOrRemove(bool applies, const std::vector<std::pair<std::string, Table>>& tables,
                   const fs::path& out) {
  for (const auto& [name, table] : tables) {
    if (applies) {
      WriteFileAtomic(out / name, table.Csv());
    } else {
      std::error_code ec;
      fs::remove(out / name, ec);
    }
  }
}

// The true loop's CSV tables (docs/report.md, "True loop"), laid out as the believed ones;
// empty tables when the store has no true loop apart from the believed one.
std::vector<std::pair<std::string, Table>> TrueLoopTables(const Analyses& a) {
  const report::CloudTables clouds = report::MakeCloudTables(a.true_clouds);
  return {{"true_envelopes.csv", report::EnvelopesTable(a.true_envelopes)},
          {"true_groups.csv", report::GroupsTable(a.true_envelopes)},
          {"true_hulls.csv", clouds.hulls},
          {"true_hull_summary.csv", clouds.hull_summary},
          {"true_clouds.csv", clouds.points},
          {"true_alpha_shapes.csv", clouds.alpha_shapes},
          {"true_vs_believed.csv", report::TrueBesideBelievedTable(a.true_beside_believed)},
          {"believed_holds_true_fails.csv",
           report::BelievedHoldsTrueFailsTable(a.true_beside_believed)}};
}

// Every CSV table of the report (docs/report.md); the comparison's, the true loop's and the
// design models' only when they apply.
void WriteTables(const Analyses& a, const std::vector<RunRow>& runs, const fs::path& results,
                 const fs::path& out) {
  const report::CloudTables clouds = report::MakeCloudTables(a.clouds);
  const std::pair<const char*, Table> tables[] = {
      {"hulls.csv", clouds.hulls},
      {"hull_summary.csv", clouds.hull_summary},
      {"clouds.csv", clouds.points},
      {"alpha_shapes.csv", clouds.alpha_shapes},
      {"ic_points.csv", report::IcPointsTable(a.lqr_runs)},
      {"stability_hulls.csv", report::StabilityHullsTable(a.stability)},
      {"envelopes.csv", report::EnvelopesTable(a.envelopes)},
      {"groups.csv", report::GroupsTable(a.envelopes)},
      {"step_table.csv", report::StepTableModel(a.steps, a.has_margins)},
      {"recommendations.csv", report::RecommendationsTable(a.steps)}};
  for (const auto& [name, table] : tables) WriteFileAtomic(out / name, table.Csv());
  WriteOrRemove(a.has_true_loop, TrueLoopTables(a), out);
  WriteOrRemove(a.design_models.applies(),
                {{"design_model_penalty.csv", report::DesignModelPenaltyTable(a.design_models)}},
                out);
  WriteOrRemove(a.has_margins,
                {{"margins.csv", report::MarginsTable(a.margins)},
                 {"margin_envelopes.csv", report::MarginEnvelopesTable(a.margin_envelopes)},
                 {"worst_designs.csv", report::WorstDesignsTable(a.worst_designs)},
                 {"worst_design_response.csv", report::WorstDesignResponseTable(a.worst_designs)},
                 {"worst_design_loops.csv", report::WorstDesignLoopsTable(a.worst_designs)}},
                out);
  WriteOrRemove(a.has_ltv,
                {{"ltv_groups.csv", report::LtvGroupsTable(a.ltv)},
                 {"ltv_disagreements.csv", report::LtvDisagreementsTable(a.ltv)}},
                out);
  WriteOrRemove(!a.ltv_windows.empty(),
                {{"ltv_window_envelope.csv", report::LtvWindowEnvelopeTable(a.ltv_windows)}}, out);
  WriteOrRemove(a.comparison.applies() && a.comparison.has_optimal,
                {{"comparison_optimal.csv", report::OptimalGapTable(a.comparison)}}, out);
  const char* comparison_files[] = {"comparison.csv", "comparison_pairs.csv",
                                    "comparison_timeseries.csv"};
  if (!a.comparison.applies()) {
    for (const char* f : comparison_files) {
      std::error_code ec;
      fs::remove(out / f, ec);
    }
    return;
  }
  const report::ComparisonTables c = report::MakeComparisonTables(a.comparison, runs, results);
  WriteFileAtomic(out / comparison_files[0], c.summary.Csv());
  WriteFileAtomic(out / comparison_files[1], c.pairs.Csv());
  WriteFileAtomic(out / comparison_files[2], c.timeseries.Csv());
}

// "N pairs both ok; failed: reference only a, <variant_label> only b, both c."
std::string PairCounts(const PairedDifference& p, const std::string& variant_label) {
  return std::to_string(p.pairs) + " pairs both ok; failed: reference only " +
         std::to_string(p.reference_only_failed) + ", " + variant_label + " only " +
         std::to_string(p.variant_only_failed) + ", both " + std::to_string(p.both_failed) + ".";
}

// The comparison's J/J* (a store with the optimal-cost bound): what the table shows.
constexpr const char* kOptimalGapText =
    "Each ok run's cost J over J*, the cost of the optimal control of its own plant known "
    "exactly (aircraft, ice, gusts) from the same start (analysis.optimal_bound; "
    "docs/controller.md, \"Optimal-cost bound\"): min, median (nearest rank), mean and max "
    "over the ok runs with a bound. A bound not solved (max_iterations, line_search_failed, "
    "qp_failed) stopped at a trajectory the plant can fly short of a KKT point: its J* lies "
    "above the optimum, so its J/J* understates the gap; such runs are in the ratios and "
    "counted by status. J* > J: runs of the group (any status) whose bound lies above their "
    "J, a bug. comparison_optimal.csv has every number.";

// "BUG: the optimal-cost bound lies above … (run id …)", or "" when no run has J* above J.
std::string BoundAboveRunText(const std::vector<std::int64_t>& ids) {
  if (ids.empty()) return "";
  constexpr std::size_t kListed = 20;
  std::string list;
  for (std::size_t i = 0; i < ids.size() && i < kListed; ++i) {
    list += (i ? ", " : "") + std::to_string(ids[i]);
  }
  if (ids.size() > kListed) list += " and " + std::to_string(ids.size() - kListed) + " more";
  // No asterisk (J*) in it: it is set in bold in report.md.
  return "BUG: the optimal-cost bound lies above the run's own cost J in " +
         std::to_string(ids.size()) + (ids.size() == 1 ? " run" : " runs") + " (run id " + list +
         "): the bound must lie below every controller's J (docs/controller.md, "
         "\"Optimal-cost bound\"; runs.csv optimal_cost_J against cost_J).";
}

// report.md's controller comparison section: one table per variant and κ.
std::string ComparisonMarkdown(const ControllerComparison& c) {
  std::string md =
      "\n## Controller comparison\n\nRuns paired by initial condition and κ; each variant "
      "against its reference, the nearest ARS-LQR variant before it in the campaign file (" +
      c.reference +
      "). Each metric: the reference's median, the other variant's median, the paired "
      "difference (variant − reference) as median [5th, 95th percentile] over the pairs where "
      "both runs are ok, and the share of those pairs where the reference is lower (better). "
      "Metrics (docs/controller.md, \"Comparison metrics\"): J, ∫|h − h_ref|, ∫|u − u_ref|, "
      "∫δė² dt, ∫δṫ² dt, sign changes of q, total variation of δe and δt, max |α − α_trim|, "
      "max |h − h_ref|, max |u − u_ref|. comparison.csv and comparison_pairs.csv have every "
      "number.\n";
  if (c.has_margins) {
    md += "\nRobustness margins (the store has them, docs/margins.md): each run's worst phase "
          "margin, delay margin and simultaneous disk α over its frozen-time designs, as "
          "median [5th, 95th percentile] over each side's ok runs; \"—\" for a variant without "
          "them (AN-NDI has no frozen-time linear design), so there is no paired difference.\n";
  }
  if (c.has_optimal) {
    md += "\n### J/J*: each run against its optimal-cost bound\n\n" + std::string(kOptimalGapText) +
          "\n\n" + report::OptimalGapTable(c).Markdown();
  }
  for (const PairedDifference& p : c.pairs) {
    md += "\n### " + p.variant + " vs " + p.reference + ", κ = " + KappaLabel(p.kappa) + "\n\n" +
          PairCounts(p, p.variant) + "\n\n" + report::PairTable(c, p).Markdown();
  }
  return md;
}

// index.html's controller comparison: the all-κ pairs (or the only κ) of each variant.
std::string ComparisonHtml(const ControllerComparison& c) {
  if (!c.applies()) return "";
  std::string h =
      "<h2>Controller comparison</h2>\n<p>Runs paired by initial condition and κ; each variant "
      "against the nearest ARS-LQR variant before it in the campaign file (" +
      HtmlEscape(c.reference) +
      "). Paired difference (variant − reference): median [5th, 95th percentile] over the "
      "pairs where both runs are ok; \"reference better\": the share of pairs where the "
      "reference is lower. Every κ: report.md and comparison_pairs.csv.</p>\n";
  if (c.has_optimal) {
    h += "<h3>J/J*: each run against its optimal-cost bound</h3>\n<p>" +
         HtmlEscape(kOptimalGapText) + "</p>\n" + report::OptimalGapTable(c).Html();
  }
  for (const PairedDifference& p : c.pairs) {
    const bool only_kappa =
        std::count_if(c.pairs.begin(), c.pairs.end(),
                      [&](const PairedDifference& q) { return q.variant == p.variant; }) == 1;
    if (!std::isnan(p.kappa) && !only_kappa) continue;
    h += "<p><b>" + HtmlEscape(p.variant) + "</b> vs " + HtmlEscape(p.reference) + ", κ = " +
         KappaLabel(p.kappa) + ": " + PairCounts(p, "variant") + "</p>\n" +
         report::PairTable(c, p).Html();
  }
  return h;
}

// One section of the report (the true loop's, the margins'), rendered to report.md and
// index.html alike: a heading, a paragraph, then a table or lines of text.
struct Section {
  std::string heading;
  std::string text;
  std::optional<Table> table;
  std::vector<std::string> lines;
};

// The sections of docs/report.md, "True loop", that apply to the store (none for a store whose
// plant is its design model and whose variants do not differ by design model).
std::vector<Section> TrueLoopSections(const Analyses& a) {
  std::vector<Section> out;
  if (a.has_true_loop) {
    out.push_back(
        {"True loop beside the believed one",
         "The believed loop is the design model's frozen-time closed loop Ā_i − B̄_iK̄_i, "
         "what ARS-LQR certifies (the envelopes above); the true loop is the applied gain "
         "K̄_i on the plant's servo-augmented Jacobians at the same frozen time "
         "(docs/plant.md). Per group over its runs (runs.csv): the largest closed-loop "
         "abscissa and the least certificate margin −Λ − abscissa of each loop, the runs whose "
         "certificate holds (margin > 0), and the run of least true margin. "
         "true_vs_believed.csv has every number; true_envelopes.csv, true_groups.csv and "
         "true_hulls.csv, true_hull_summary.csv, true_clouds.csv, true_alpha_shapes.csv are "
         "the envelopes and eigenvalue clouds of the true loop, laid out as the believed "
         "ones.",
         report::TrueBesideBelievedTable(a.true_beside_believed),
         {}});
  }
  if (a.design_models.applies()) {
    Section s{"Design model against the exact one",
              "Each variant that differs from others only by its design model "
              "([controller.design_model]: the same flight, plant and runs, named "
              "<scenario>.<label>) against the one of them whose design model is exact (ice = "
              "\"exact\", κ factor 1, no delay): runs paired by (initial condition, κ, N). "
              "Over the pairs where both runs are ok: J/J_exact, and max|h − h_ref| minus the "
              "exact run's, median (nearest rank) and max; then the pairs where only the exact "
              "run, only this one or neither is ok. design_model_penalty.csv has every number.",
              std::nullopt,
              {}};
    if (!a.design_models.rows.empty()) {
      s.table = report::DesignModelPenaltyTable(a.design_models);
    }
    for (const std::string& stem : a.design_models.stems_without_exact) {
      s.lines.push_back(stem + ": no variant with the exact design model (ice = \"exact\", "
                        "κ factor 1, no delay), so no paired penalty.");
    }
    out.push_back(std::move(s));
  }
  if (a.has_true_loop) {
    Section s{"Believed certificate holds, true one fails",
              "Every group (variant, κ, N) where the believed certificate holds for all its "
              "runs (min_certificate_margin > 0) but the true one fails for some run "
              "(min_true_certificate_margin ≤ 0), with its worst run: the one of least true "
              "margin (believed_holds_true_fails.csv).",
              report::BelievedHoldsTrueFailsTable(a.true_beside_believed),
              {}};
    if (s.table->empty()) {
      s.table.reset();
      s.lines.push_back(
          "None: in every group whose believed certificate holds for all runs, the true one "
          "holds too.");
    }
    out.push_back(std::move(s));
  }
  return out;
}

// docs/report.md, "Robustness margins": present when some frozen record has margins.
std::vector<Section> MarginsSections(const Analyses& a) {
  if (!a.has_margins) return {};
  std::vector<Section> out = {{"Robustness margins",
           "The margins of the loop as flown at each frozen-time ARS-LQR design "
           "([analysis] margins = true; docs/margins.md), per group over its designs (one per "
           "run and frozen time whose margins were computed): the least phase margin and delay "
           "margin of each channel (δe, δt; loop at a time, the other loop closed), the least "
           "simultaneous disk margin α with its gain and phase margin, the lower gain margin "
           "closest to 0 dB over both channels; the share of designs meeting the paper's claim "
           "(gain margin ≤ −6 dB and ≥ 6 dB and phase margin ≥ 60° on both channels), "
           "MIL-F-9490D's 6 dB / 45°, and a delay margin above 0.05 s on both channels (half "
           "the 0.1 s step: a zero-order hold at the simulation step acts as a delay of about "
           "half a step); the worst design, of least phase margin over both channels, with "
           "its least delay margin. margins.csv has every number.",
           report::MarginsTable(a.margins),
           {}}};
  out.push_back(
      {"Margin envelopes over frozen time",
       "Per group and frozen time, across its runs' designs with margins: the min, 5th "
       "percentile, median, 95th percentile and max of the phase margin and the delay margin "
       "of each channel and of the simultaneous disk margin α (margin_envelopes.csv; quantiles "
       "as for the stability envelopes). Below, per group, the least 5th percentile of each "
       "over the run, with its time.",
       report::MarginEnvelopeSummaryTable(a.margin_envelopes),
       {}});
  Section worst{"Worst design per group",
                "The design of least phase margin of each group (the worst design above), "
                "re-flown: frozen.bin keeps each design's margins, not its matrices, so its run "
                "is flown again from the store's campaign.toml with icestab's own API, that "
                "frozen time's design is checked to reproduce the stored margins, and its loop "
                "broken at the plant inputs, K̄_p(sI − Ā_p)⁻¹B̄_p, is evaluated channel by "
                "channel with the other loop closed (worst_design_response.csv; its "
                "realization in worst_design_loops.csv). The stored margins of the design, and "
                "whether its response is drawn.",
                report::WorstDesignsTable(a.worst_designs),
                {}};
  if (worst.table->empty()) {
    worst.table.reset();
    worst.lines.push_back("No group has a design with margins.");
  }
  out.push_back(std::move(worst));
  return out;
}

// At most this many disagreeing runs are displayed (ltv_disagreements.csv has them all).
constexpr std::size_t kShownDisagreements = 40;

// docs/report.md, "Frozen time against time-varying": present when some run has the
// time-varying analysis (analysis.ltv).
std::vector<Section> LtvSections(const Analyses& a) {
  if (!a.has_ltv) return {};
  std::vector<Section> out = {
      {"Frozen time against time-varying",
       "The frozen-time certificates (every frozen-time closed loop's spectrum left of −Λ, "
       "believed and true loop: min_certificate_margin > 0 and min_true_certificate_margin > 0) "
       "against the certificate of the time-varying closed loop along the run ([analysis] ltv = "
       "true; docs/ltv.md): ‖Φ(t, s)‖ ≤ c·e^{r(t − s)} proven on the step grid, certified when "
       "r < 0. Per group over its runs: the runs certified (a run without the analysis counts "
       "as not), the runs whose frozen-time certificates all hold, the largest rate bound r "
       "with that run's c, the largest growth σ_max(Φ(t + W, t)) over a window with its run and "
       "start time, and the runs whose verdicts disagree. ltv_groups.csv has every number.",
       report::LtvGroupsTable(a.ltv),
       {}}};
  std::size_t holds = 0;
  for (const report::LtvDisagreement& d : a.ltv.disagreements) holds += d.frozen_holds ? 1 : 0;
  const std::size_t total = a.ltv.disagreements.size();
  const std::string text =
      "Every run whose frozen-time certificates all hold while the time-varying one does not (" +
      std::to_string(holds) +
      " runs), then every run certified by the time-varying analysis while some frozen-time "
      "certificate fails (" +
      std::to_string(total - holds) +
      " runs); a run without either verdict is in neither. Each with its frozen-time margins, r, "
      "c, its worst window's growth and start and its growth exponent ln σ_max(Φ(T, 0))/T "
      "(ltv_disagreements.csv).";
  Section s{"Frozen-time certificates hold, time-varying one does not (and the reverse)",
            text,
            report::LtvDisagreementsTable(a.ltv, kShownDisagreements),
            {}};
  if (total == 0) {
    s.table.reset();
    s.lines.push_back("None: every run with both verdicts has the same one.");
  } else if (total > kShownDisagreements) {
    s.lines.push_back("The first " + std::to_string(kShownDisagreements) + " of " +
                      std::to_string(total) + " runs; ltv_disagreements.csv has them all.");
  }
  out.push_back(std::move(s));
  Section w{"Window growth over time",
            "Per group and window start time t, across its runs: the min, 5th percentile, "
            "median, 95th percentile and max of ln σ_max(Φ(t + W, t)), the logarithm of the "
            "largest growth of the variational closed loop over the window [t, t + W] (" +
                (a.ltv_window_settings.empty() ? std::string("analysis.ltv_window_s, "
                                                             "ltv_window_stride_s")
                                               : a.ltv_window_settings) +
                "; every run's series in the store's ltv_windows.bin; quantiles as for the "
                "stability envelopes; ltv_window_envelope.csv has every start time). The 0 line "
                "divides growth from decay: above it (σ_max > 1) some perturbation of the state "
                "(SI units, docs/ltv.md) present at t is larger at t + W, the loop amplifies it "
                "over the window; below it every perturbation has shrunk by t + W. The largest "
                "max is each group's worst window of runs.csv (ltv_max_window_growth = "
                "σ_max). Below, per group: the runs with a series (those shorter than one "
                "window have none), the range of the median over time, the largest median, 95th "
                "percentile and max and the least min with their start times, and the (run, "
                "window) pairs above the 0 line.",
            std::nullopt,
            {}};
  if (a.ltv_windows_absent) {
    w.lines.push_back(
        "The window series is absent: this store was written before icestab kept each run's "
        "windows (ltv_windows.bin), so only each run's worst window (runs.csv "
        "ltv_max_window_growth, above) is known; run the campaign again for the envelope.");
  } else {
    w.table = report::LtvWindowEnvelopeSummaryTable(a.ltv_windows);
  }
  out.push_back(std::move(w));
  return out;
}

std::string SectionsMarkdown(const std::vector<Section>& sections) {
  std::string md;
  for (const Section& s : sections) {
    md += "\n## " + s.heading + "\n\n" + s.text + "\n";
    if (s.table) md += "\n" + s.table->Markdown();
    if (!s.lines.empty()) md += "\n";
    for (const std::string& line : s.lines) md += (s.lines.size() > 1 ? "- " : "") + line + "\n";
  }
  return md;
}

std::string SectionsHtml(const std::vector<Section>& sections) {
  std::string h;
  for (const Section& s : sections) {
    h += "<h2>" + HtmlEscape(s.heading) + "</h2>\n<p>" + HtmlEscape(s.text) + "</p>\n";
    if (s.table) h += s.table->Html();
    for (const std::string& line : s.lines) h += "<p>" + HtmlEscape(line) + "</p>\n";
  }
  return h;
}

std::string MarkdownReport(const fs::path& results, const ReportOutcome& outcome,
                           const Analyses& a, double step_tolerance) {
  std::ostringstream md;
  md << "# icestab report: " << results.string() << "\n\n";
  if (outcome.partial) {
    md << "**PARTIAL RESULTS: " << outcome.runs_done << " of " << outcome.runs_total
       << " runs done; missing: " << outcome.missing
       << ".** Every number below is over the finished runs only.\n\n";
  } else {
    md << "Complete: " << outcome.runs_done << " of " << outcome.runs_total << " runs.\n\n";
  }
  md << "Run statuses:";
  for (const auto& [s, n] : a.statuses) md << " " << s << " " << n << ";";
  if (!a.bound_above_run.empty()) md << "\n\n**" << BoundAboveRunText(a.bound_above_run) << "**";
  md << "\n\n## Relinearization step (paper Table 9 generalised)\n\n"
     << "J over initial conditions; J/J(3) and J/J(best) are means of per-initial-condition "
        "ratios (paired). The paper's column is its Table 9 normalized to N = 3.\n\n"
     << report::StepTableModel(a.steps, a.has_margins).Markdown();
  md << "\nRecommendations (largest N within " << Fixed(100 * step_tolerance, 3)
     << "% of the best cost with every run stable"
     << (a.require_ltv_certificate
             ? " and certified by the time-varying analysis, report.require_ltv_certificate"
             : "")
     << "):\n\n";
  for (const StepRecommendation& r : a.steps.recommendations) {
    md << "- " << r.variant << ", κ = " << Fixed(r.kappa, 4) << ": " << r.reason << "\n";
  }
  md << "\n## Stability envelopes\n\nPer group, over frozen time and across runs "
        "(envelopes.csv has every time): the closed-loop spectral abscissa, Λ and the "
        "certificate margin −Λ − abscissa.\n\n"
     << report::GroupsTable(a.envelopes).Markdown();
  if (!a.no_frozen.empty()) {
    md << "\nNot in the envelopes, clouds, step table or stability map:";
    for (const std::string& v : a.no_frozen) md << " " << v;
    md << " (AN-NDI and LTV-MPC: they record no frozen-time linear designs, so there are no "
          "closed-loop eigenvalues, Λ or certificates to show; see the controller "
          "comparison).\n";
  }
  md << "\nQuantiles: exact (nearest rank) while a cell holds at most 512 runs, else a "
        "deterministic compactor summary with rank error below n·⌈log2(n/512)⌉/512 "
        "(docs/report.md). Figures: figures/*.svg and *.pdf, and index.html.\n";
  if (a.comparison.applies()) md << ComparisonMarkdown(a.comparison);
  md << SectionsMarkdown(TrueLoopSections(a));
  md << SectionsMarkdown(MarginsSections(a));
  md << SectionsMarkdown(LtvSections(a));
  return md.str();
}

// The figures inline (their SVG), with captions and links to the PDFs.
std::string HtmlFigures(const fs::path& out, const std::string& figures_note) {
  std::string note = figures_note;
  std::string h;
  if (note.empty()) {
    try {
      for (const report::FigureEntry& f : report::ReadFigureList(out / "figures" / "figures.json")) {
        std::string svg = ReadFile(out / "figures" / (f.name + ".svg"));
        const std::size_t start = svg.find("<svg");
        if (start == std::string::npos) continue;
        h += "<figure id=\"fig-" + HtmlEscape(f.name) + "\">" + svg.substr(start) +
             "<figcaption><b>" + HtmlEscape(f.title) + ".</b> " + HtmlEscape(f.caption) +
             " (<a href=\"figures/" + HtmlEscape(f.name) + ".pdf\">PDF</a>)</figcaption>"
             "</figure>\n";
      }
    } catch (const std::exception& e) {
      note = e.what();
    }
  }
  if (!note.empty()) return "<p class=\"partial\">No figures: " + HtmlEscape(note) + "</p>\n";
  return h;
}

std::string HtmlPage(const fs::path& results, const fs::path& out, const ReportOutcome& outcome,
                     const Analyses& a) {
  std::ostringstream h;
  h << "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
    << "<title>icestab report: " << HtmlEscape(results.filename().string()) << "</title>"
    << "<style>body{font-family:sans-serif;max-width:62em;margin:1em auto;padding:0 1em;"
       "line-height:1.4}table{border-collapse:collapse;font-size:90%}td,th{border:1px solid "
       "#aaa;padding:2px 6px;text-align:right}th{background:#eee}figure{margin:1.5em 0;"
       "break-inside:avoid}figure svg{max-width:100%;height:auto;display:block}"
       "figcaption{font-size:90%;color:#333}.partial{color:#b00;font-weight:bold}"
       "@media print{body{max-width:none}}</style></head><body>\n";
  h << "<h1>icestab report: " << HtmlEscape(results.string()) << "</h1>\n";
  if (outcome.partial) {
    h << "<p class=\"partial\">PARTIAL RESULTS: " << outcome.runs_done << " of "
      << outcome.runs_total << " runs done; missing: " << HtmlEscape(outcome.missing)
      << ". Every number is over the finished runs only.</p>\n";
  } else {
    h << "<p>Complete: " << outcome.runs_done << " of " << outcome.runs_total << " runs.</p>\n";
  }
  h << "<p>Run statuses:";
  for (const auto& [k, v] : a.statuses) h << " " << HtmlEscape(k) << " " << v << ";";
  h << "</p>\n";
  if (!a.bound_above_run.empty()) {
    h << "<p class=\"partial\">" << HtmlEscape(BoundAboveRunText(a.bound_above_run)) << "</p>\n";
  }
  h << "<h2>Beside the paper</h2>\n<p>Relinearization step N (paper Table 9: J normalized "
       "to N = 3; icestab: mean over initial conditions of J(N)/J(3), paired).</p>\n"
    << report::StepTableModel(a.steps, a.has_margins).Html() << "<ul>";
  for (const StepRecommendation& r : a.steps.recommendations) {
    h << "<li>" << HtmlEscape(r.variant) << ", κ = " << Fixed(r.kappa, 4) << ": "
      << HtmlEscape(r.reason) << "</li>";
  }
  h << "</ul>\n<p>Paper Fig. 13: the frozen-time closed-loop eigenvalue nearest the axis is in "
       "the left half-plane at all times over 100 initial conditions. icestab, per group: the "
       "largest closed-loop abscissa over all runs and times, and the worst certificate margin "
       "−Λ − abscissa (positive: every eigenvalue lies left of −Λ).</p>\n"
    << report::GroupsTable(a.envelopes).Html() << ComparisonHtml(a.comparison)
    << SectionsHtml(TrueLoopSections(a)) << SectionsHtml(MarginsSections(a))
    << SectionsHtml(LtvSections(a)) << "<h2>Figures</h2>\n"
    << HtmlFigures(out, outcome.figures_note);
  h << "<h2>Tables</h2><p>Every table is beside this page as CSV: step_table.csv, "
       "recommendations.csv, envelopes.csv, groups.csv, hulls.csv, hull_summary.csv, "
       "clouds.csv, alpha_shapes.csv, ic_points.csv, stability_hulls.csv (and, with several "
       "controllers, comparison.csv, comparison_pairs.csv, comparison_timeseries.csv"
    << (a.comparison.applies() && a.comparison.has_optimal ? ", comparison_optimal.csv" : "")
    << ").";
  if (a.has_true_loop) {
    h << " The true loop: true_vs_believed.csv, believed_holds_true_fails.csv, "
         "true_envelopes.csv, true_groups.csv, true_hulls.csv, true_hull_summary.csv, "
         "true_clouds.csv, true_alpha_shapes.csv.";
  }
  if (a.design_models.applies()) h << " The design models: design_model_penalty.csv.";
  if (a.has_margins) {
    h << " The robustness margins: margins.csv, margin_envelopes.csv, worst_designs.csv, "
         "worst_design_response.csv, worst_design_loops.csv.";
  }
  if (a.has_ltv) {
    h << " Frozen time against time-varying: ltv_groups.csv, ltv_disagreements.csv"
      << (a.ltv_windows.empty() ? "." : ", ltv_window_envelope.csv.");
  }
  h << "</p>\n</body></html>\n";
  return h.str();
}

}  // namespace

namespace {

// A partial store's missing runs as id ranges (the store's ids: a shard's only), the first
// kMaxListedRanges of them; "" when none is missing.
std::string MissingRuns(const ResultsReader& store) {
  constexpr int kMaxListedRanges = 10;
  const ShardSpec& shard = store.shard();
  const std::int64_t step = shard.active() ? shard.count : 1;
  const std::int64_t first_id = shard.active() ? shard.index - 1 : 0;
  std::string ranges;
  std::int64_t missing = 0;
  int listed = 0, unlisted = 0;
  std::size_t r = 0;  // rows are in increasing id order (ResultsReader checks it)
  std::int64_t start = -1, last = -1;
  const auto close = [&] {
    if (start < 0) return;
    if (listed < kMaxListedRanges) {
      ranges += (listed ? ", " : "") + std::to_string(start) +
                (last != start ? "–" + std::to_string(last) : std::string());
      ++listed;
    } else {
      ++unlisted;
    }
    start = -1;
  };
  for (std::int64_t id = first_id; id < store.total_runs(); id += step) {
    while (r < store.runs().size() && store.runs()[r].run_id < id) ++r;
    if (r < store.runs().size() && store.runs()[r].run_id == id) {
      close();
      continue;
    }
    ++missing;
    if (start < 0) start = id;
    last = id;
  }
  close();
  std::string own;
  if (missing > 0) {
    own = (missing == 1 ? "run " : "runs ") + ranges;
    if (unlisted > 0) own += " and " + std::to_string(unlisted) + " more ranges";
    own += " (" + std::to_string(missing) + (missing == 1 ? " run)" : " runs)");
  }
  if (!shard.active()) return own;
  return "the other shards' runs (this store is shard " + shard.Name() +
         ": icestab merge joins the shards), and of its own " + (own.empty() ? "none" : own);
}

}  // namespace

ReportOutcome WriteReport(const fs::path& results, const fs::path& out, double step_tolerance) {
  const ResultsReader store(results);
  ReportOutcome outcome;
  outcome.out = out;
  outcome.runs_total = store.total_runs();
  outcome.runs_done = static_cast<std::int64_t>(store.runs().size());
  outcome.partial = !store.complete();
  outcome.missing = MissingRuns(store);
  const Analyses a = Analyse(store, results, step_tolerance);
  outcome.groups = static_cast<int>(a.envelopes.size());
  WriteTables(a, store.runs(), results, out);
  WriteFileAtomic(out / "report.md", MarkdownReport(results, outcome, a, step_tolerance));
  // Figures: drawn by tools/report_figures.py from the CSV tables above (it computes nothing).
  outcome.figures_note = report::DrawFigures(results, out);
  outcome.interrupted = ReportInterrupted();
  WriteFileAtomic(out / "index.html", HtmlPage(results, out, outcome, a));
  return outcome;
}

}  // namespace icestab
