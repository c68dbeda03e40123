// SPDX-License-Identifier: GPL-3.0-or-later
#include "icestab/report/report.hpp"

#include <cmath>
#include <cstdio>
#include <sstream>

#include "icestab/analysis/envelope.hpp"
#include "icestab/analysis/step_table.hpp"
#include "icestab/campaign/results_store.hpp"
#include "icestab/common/text.hpp"

namespace icestab {
namespace {

std::string Num(double v) { return FormatExact(v); }

std::string Fixed(double v, int digits) {
  if (!std::isfinite(v)) return "—";
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*g", digits, v);
  return buf;
}

std::string LoopLabel(int loop) { return std::to_string(loop); }

void AppendSpread(const Spread& s, std::string* out) {
  for (double v : {s.min, s.p05, s.median, s.p95, s.max}) {
    *out += ',';
    AppendExact(v, out);
  }
}

}  // namespace

ReportOutcome WriteReport(const std::filesystem::path& results, const std::filesystem::path& out) {
  const ResultsReader store(results);
  ReportOutcome outcome;
  outcome.out = out;
  outcome.runs_total = store.total_runs();
  outcome.runs_done = static_cast<std::int64_t>(store.runs().size());
  outcome.partial = !store.complete();

  const std::vector<GroupEnvelope> envelopes = ComputeEnvelopes(store);
  const StepTable steps = ComputeStepTable(store.runs(), ReadTimings(results));
  outcome.groups = static_cast<int>(envelopes.size());

  // envelopes.csv: one row per group and frozen time.
  std::string env = "variant,kappa,steps,loop,t";
  for (const char* stat : {"cl_abscissa", "lambda", "margin", "ol_abscissa"}) {
    for (const char* q : {"min", "p05", "median", "p95", "max"}) {
      env += std::string(",") + stat + "_" + q;
    }
  }
  env += ",fraction_stable,n,exact\n";
  std::string groups = "variant,kappa,steps,loop,runs,worst_margin,worst_margin_run,"
                       "worst_margin_t,least_damping,least_damped_freq_rad_s,least_damped_run,"
                       "least_damped_t\n";
  for (const GroupEnvelope& g : envelopes) {
    const std::string head = "\"" + g.key.variant + "\"," + Num(g.key.kappa) + "," +
                             std::to_string(g.key.steps) + "," + LoopLabel(g.key.loop);
    for (const EnvelopeRow& r : g.rows) {
      env += head + "," + Num(r.t);
      AppendSpread(r.cl_abscissa, &env);
      AppendSpread(r.lambda, &env);
      AppendSpread(r.margin, &env);
      AppendSpread(r.ol_abscissa, &env);
      env += ',';
      AppendExact(r.fraction_stable, &env);
      env += ',';
      env += std::to_string(r.cl_abscissa.n);
      env += r.cl_abscissa.exact ? ",1\n" : ",0\n";
    }
    groups += head + "," + std::to_string(g.runs) + "," + Num(g.worst_margin) + "," +
              std::to_string(g.worst_margin_run) + "," + Num(g.worst_margin_t) + "," +
              Num(g.least_damping) + "," + Num(g.least_damped_freq) + "," +
              std::to_string(g.least_damped_run) + "," + Num(g.least_damped_t) + "\n";
  }
  std::string table = "variant,kappa,steps,runs,J_mean,J_median,J_p95,J_over_N3,J_over_best,"
                      "paper_J_over_N3,stable_fraction,worst_margin,worst_u_err_mps,"
                      "mean_settling_s,redesigns_per_run,wall_ms_per_run\n";
  for (const StepRow& r : steps.rows) {
    table += "\"" + r.variant + "\"," + Num(r.kappa) + "," + std::to_string(r.steps) + "," +
             std::to_string(r.runs) + "," + Num(r.j_mean) + "," + Num(r.j_median) + "," +
             Num(r.j_p95) + "," + Num(r.j_over_n3) + "," + Num(r.j_over_best) + "," +
             (r.paper_over_n3 ? Num(*r.paper_over_n3) : "") + "," + Num(r.stable_fraction) + "," +
             Num(r.worst_margin) + "," + Num(r.worst_u_err_mps) + "," + Num(r.mean_settling_s) +
             "," + Num(r.redesigns_per_run) + "," + Num(r.wall_ms_per_run) + "\n";
  }
  std::string recs = "variant,kappa,recommended_steps,reason\n";
  for (const StepRecommendation& r : steps.recommendations) {
    recs += "\"" + r.variant + "\"," + Num(r.kappa) + "," + std::to_string(r.steps) + ",\"" +
            r.reason + "\"\n";
  }

  // report.md
  std::ostringstream md;
  md << "# icestab report: " << results.string() << "\n\n";
  if (outcome.partial) {
    md << "**PARTIAL RESULTS: " << outcome.runs_done << " of " << outcome.runs_total
       << " runs done.** Every number below is over the finished runs only.\n\n";
  } else {
    md << "Complete: " << outcome.runs_done << " of " << outcome.runs_total << " runs.\n\n";
  }
  std::map<std::string, int> statuses;
  for (const RunRow& r : store.runs()) ++statuses[r.status];
  md << "Run statuses:";
  for (const auto& [s, n] : statuses) md << " " << s << " " << n << ";";
  md << "\n\n## Relinearization step (paper Table 9 generalised)\n\n"
     << "J over initial conditions; J/J(3) and J/J(best) are means of per-initial-condition "
        "ratios (paired). The paper's column is its Table 9 normalized to N = 3.\n\n"
     << "| variant | κ | N | runs | J mean | J median | J p95 | J/J(3) | paper J/J(3) | J/J(best) "
        "| stable | worst margin | ms/run |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|\n";
  for (const StepRow& r : steps.rows) {
    md << "| " << r.variant << " | " << Fixed(r.kappa, 4) << " | " << r.steps << " | " << r.runs
       << " | " << Fixed(r.j_mean, 6) << " | " << Fixed(r.j_median, 6) << " | "
       << Fixed(r.j_p95, 6) << " | " << Fixed(r.j_over_n3, 5) << " | "
       << (r.paper_over_n3 ? Fixed(*r.paper_over_n3, 5) : "—") << " | "
       << Fixed(r.j_over_best, 5) << " | " << Fixed(100 * r.stable_fraction, 4) << "% | "
       << Fixed(r.worst_margin, 3) << " | " << Fixed(r.wall_ms_per_run, 3) << " |\n";
  }
  md << "\nRecommendations (largest N within 2% of the best cost with every run stable):\n\n";
  for (const StepRecommendation& r : steps.recommendations) {
    md << "- " << r.variant << ", κ = " << Fixed(r.kappa, 4) << ": " << r.reason << "\n";
  }
  md << "\n## Stability envelopes\n\nPer group, over frozen time and across runs "
        "(envelopes.csv has every time): the closed-loop spectral abscissa, Λ and the "
        "certificate margin −Λ − abscissa.\n\n"
     << "| variant | κ | N | loop | runs | max abscissa (any time) | worst margin (run, t) | "
        "least damping ζ (ω rad/s) |\n|---|---|---|---|---|---|---|---|\n";
  for (const GroupEnvelope& g : envelopes) {
    double worst = -1e300;
    for (const EnvelopeRow& r : g.rows) worst = std::max(worst, r.cl_abscissa.max);
    md << "| " << g.key.variant << " | " << Fixed(g.key.kappa, 4) << " | " << g.key.steps
       << " | " << g.key.loop << " | " << g.runs << " | " << Fixed(worst, 4) << " | "
       << Fixed(g.worst_margin, 4) << " (run " << g.worst_margin_run << ", t = "
       << Fixed(g.worst_margin_t, 4) << " s) | " << Fixed(g.least_damping, 4) << " ("
       << Fixed(g.least_damped_freq, 4) << ") |\n";
  }
  md << "\nQuantiles: exact (nearest rank) while a cell holds at most 512 runs, else a "
        "deterministic compactor summary with rank error below n·⌈log2(n/512)⌉/512 "
        "(docs/report.md). Figures and the HTML page are not produced yet.\n";

  WriteFileAtomic(out / "envelopes.csv", env);
  WriteFileAtomic(out / "groups.csv", groups);
  WriteFileAtomic(out / "step_table.csv", table);
  WriteFileAtomic(out / "recommendations.csv", recs);
  WriteFileAtomic(out / "report.md", md.str());
  return outcome;
}

}  // namespace icestab
