// SPDX-License-Identifier: GPL-3.0-or-later
#include "icestab/report/report.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <map>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include <cstdlib>
#include <fstream>
#include <sys/wait.h>

#include "icestab/analysis/clouds.hpp"
#include "icestab/analysis/comparison.hpp"
#include "icestab/analysis/envelope.hpp"
#include "icestab/analysis/step_table.hpp"
#include "icestab/campaign/results_store.hpp"
#include "icestab/analysis/step_table.hpp"
#include "icestab/common/text.hpp"
#include <unistd.h>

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


// Runs /usr/bin/python3 tools/report_figures.py REPORT_DIR RESULTS_DIR; returns "" on success,
// else why no figures were drawn.
std::string DrawFigures(const std::filesystem::path& results, const std::filesystem::path& out) {
  namespace fs = std::filesystem;
  const char* env_python = std::getenv("ICESTAB_PYTHON");
  const std::string python = env_python != nullptr ? env_python : "/usr/bin/python3";
  fs::path script = fs::path(ICESTAB_SOURCE_DIR) / "tools" / "report_figures.py";
  if (!fs::exists(script)) script = fs::path("tools") / "report_figures.py";
  if (!fs::exists(script)) return "tools/report_figures.py not found";
  // The script's environment: ours, with OPENBLAS_NUM_THREADS=1 unless it is set (numpy's
  // OpenBLAS otherwise starts a thread per core that spins while the single-threaded script
  // draws: 1.5 s of system time on table9_steps' report, measured). Built before fork: the
  // child only calls execve.
  std::vector<std::string> env_text;
  bool has_blas_threads = false;
  for (char** e = environ; *e != nullptr; ++e) {
    env_text.emplace_back(*e);
    has_blas_threads |= env_text.back().rfind("OPENBLAS_NUM_THREADS=", 0) == 0;
  }
  if (!has_blas_threads) env_text.emplace_back("OPENBLAS_NUM_THREADS=1");
  std::vector<char*> envp;
  for (std::string& e : env_text) envp.push_back(e.data());
  envp.push_back(nullptr);
  std::string python_arg = python, script_arg = script.string(), out_arg = out.string(),
              results_arg = results.string();
  char* const argv[] = {python_arg.data(), script_arg.data(), out_arg.data(), results_arg.data(),
                        nullptr};
  const pid_t pid = fork();
  if (pid < 0) return "cannot start the figure script";
  if (pid == 0) {
    execve(python.c_str(), argv, envp.data());
    _exit(127);
  }
  int status = 0;
  waitpid(pid, &status, 0);
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
    return "the figure script failed (" + python + " " + script.string() + ", exit " +
           std::to_string(WIFEXITED(status) ? WEXITSTATUS(status) : -1) +
           "); is python3-matplotlib installed?";
  }
  return "";
}

std::string HtmlEscape(const std::string& s) {
  std::string o;
  for (const char c : s) {
    switch (c) {
      case '<': o += "&lt;"; break;
      case '>': o += "&gt;"; break;
      case '&': o += "&amp;"; break;
      case '"': o += "&quot;"; break;
      default: o += c;
    }
  }
  return o;
}

std::string ReadAll(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// The figure list written by the script: [{"name": ..., "title": ..., "caption": ...}, ...].
struct FigureEntry {
  std::string name, title, caption;
};
std::vector<FigureEntry> ReadFigureList(const std::filesystem::path& file) {
  const std::string j = ReadAll(file);
  std::vector<FigureEntry> out;
  auto field = [&j](std::size_t from, const std::string& key, std::size_t* end) {
    const std::size_t k = j.find("\"" + key + "\"", from);
    if (k == std::string::npos) return std::string();
    std::size_t p = j.find('"', j.find(':', k) + 1) + 1;
    std::string v;
    for (; p < j.size() && j[p] != '"'; ++p) {
      if (j[p] == '\\' && p + 1 < j.size()) {
        ++p;
        v += j[p] == 'n' ? '\n' : j[p];
      } else {
        v += j[p];
      }
    }
    *end = p;
    return v;
  };
  std::size_t pos = 0;
  while ((pos = j.find('{', pos)) != std::string::npos) {
    const std::size_t close = j.find('}', pos);
    FigureEntry e;
    std::size_t end = pos;
    e.name = field(pos, "name", &end);
    e.title = field(pos, "title", &end);
    e.caption = field(pos, "caption", &end);
    if (!e.name.empty()) out.push_back(e);
    pos = close == std::string::npos ? j.size() : close + 1;
  }
  return out;
}

void WriteHtml(const std::filesystem::path& results, const std::filesystem::path& out,
               const ReportOutcome& outcome, const StepTable& steps,
               const std::vector<GroupEnvelope>& envelopes,
               const std::map<std::string, int>& statuses, const std::string& comparison_html) {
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
      << outcome.runs_total << " runs done. Every number is over the finished runs only.</p>\n";
  } else {
    h << "<p>Complete: " << outcome.runs_done << " of " << outcome.runs_total << " runs.</p>\n";
  }
  h << "<p>Run statuses:";
  for (const auto& [k, v] : statuses) h << " " << HtmlEscape(k) << " " << v << ";";
  h << "</p>\n<h2>Beside the paper</h2>\n<p>Relinearization step N (paper Table 9: J normalized "
       "to N = 3; icestab: mean over initial conditions of J(N)/J(3), paired).</p>\n<table><tr>"
       "<th>variant</th><th>κ</th><th>N</th><th>runs</th><th>J mean</th><th>J/J(3)</th>"
       "<th>paper J/J(3)</th><th>J/J(best)</th><th>stable</th><th>worst margin</th></tr>\n";
  for (const StepRow& r : steps.rows) {
    h << "<tr><td>" << HtmlEscape(r.variant) << "</td><td>" << Fixed(r.kappa, 4) << "</td><td>"
      << r.steps << "</td><td>" << r.runs << "</td><td>" << Fixed(r.j_mean, 6) << "</td><td>"
      << Fixed(r.j_over_n3, 5) << "</td><td>"
      << (r.paper_over_n3 ? Fixed(*r.paper_over_n3, 5) : "—") << "</td><td>"
      << Fixed(r.j_over_best, 5) << "</td><td>" << Fixed(100 * r.stable_fraction, 4)
      << "%</td><td>" << Fixed(r.worst_margin, 3) << "</td></tr>\n";
  }
  h << "</table>\n<ul>";
  for (const StepRecommendation& r : steps.recommendations) {
    h << "<li>" << HtmlEscape(r.variant) << ", κ = " << Fixed(r.kappa, 4) << ": "
      << HtmlEscape(r.reason) << "</li>";
  }
  h << "</ul>\n<p>Paper Fig. 13: the frozen-time closed-loop eigenvalue nearest the axis is in "
       "the left half-plane at all times over 100 initial conditions. icestab, per group: the "
       "largest closed-loop abscissa over all runs and times, and the worst certificate margin "
       "−Λ − abscissa (positive: every eigenvalue lies left of −Λ).</p>\n<table><tr>"
       "<th>variant</th><th>κ</th><th>N</th><th>loop</th><th>runs</th><th>max abscissa</th>"
       "<th>worst margin</th><th>least damping ζ</th></tr>\n";
  for (const GroupEnvelope& g : envelopes) {
    double worst = -1e300;
    for (const EnvelopeRow& r : g.rows) worst = std::max(worst, r.cl_abscissa.max);
    h << "<tr><td>" << HtmlEscape(g.key.variant) << "</td><td>" << Fixed(g.key.kappa, 4)
      << "</td><td>" << g.key.steps << "</td><td>" << g.key.loop << "</td><td>" << g.runs
      << "</td><td>" << Fixed(worst, 4) << "</td><td>" << Fixed(g.worst_margin, 4) << "</td><td>"
      << Fixed(g.least_damping, 4) << "</td></tr>\n";
  }
  h << "</table>\n" << comparison_html << "<h2>Figures</h2>\n";
  if (!outcome.figures_note.empty()) {
    h << "<p class=\"partial\">No figures: " << HtmlEscape(outcome.figures_note) << "</p>\n";
  } else {
    for (const FigureEntry& f : ReadFigureList(out / "figures" / "figures.json")) {
      std::string svg = ReadAll(out / "figures" / (f.name + ".svg"));
      const std::size_t start = svg.find("<svg");
      if (start == std::string::npos) continue;
      svg = svg.substr(start);
      h << "<figure id=\"fig-" << HtmlEscape(f.name) << "\">" << svg << "<figcaption><b>"
        << HtmlEscape(f.title) << ".</b> " << HtmlEscape(f.caption) << " (<a href=\"figures/"
        << HtmlEscape(f.name) << ".pdf\">PDF</a>)</figcaption></figure>\n";
    }
  }
  h << "<h2>Tables</h2><p>Every table is beside this page as CSV: step_table.csv, "
       "recommendations.csv, envelopes.csv, groups.csv, hulls.csv, hull_summary.csv, "
       "clouds.csv, alpha_shapes.csv, ic_points.csv, stability_hulls.csv (and, with several "
       "controllers, comparison.csv, comparison_pairs.csv, comparison_timeseries.csv).</p>\n</body></html>\n";
  WriteFileAtomic(out / "index.html", h.str());
}
}  // namespace

namespace {

std::string KappaLabel(double k) { return std::isnan(k) ? "all" : Num(k); }

// The controller comparison (docs/report.md): comparison.csv, comparison_pairs.csv,
// comparison_timeseries.csv (the recorded time series of paired runs, for the overlay figure)
// and its report.md section.
void AppendComparison(const ControllerComparison& c, const std::vector<RunRow>& runs,
                      const std::filesystem::path& results, std::ostringstream* md,
                      std::string* html, const std::filesystem::path& out) {
  const auto& metrics = ComparedMetrics();
  std::string summary = "variant,controller,kappa,runs,failures,metric,p05,median,p95\n";
  for (const VariantSummary& s : c.summaries) {
    for (std::size_t m = 0; m < metrics.size(); ++m) {
      summary += "\"" + s.variant + "\"," + s.controller + "," + KappaLabel(s.kappa) + "," +
                 std::to_string(s.runs) + "," + std::to_string(s.failures) + "," +
                 metrics[m].name + "," + Num(s.metrics[m].p05) + "," + Num(s.metrics[m].median) +
                 "," + Num(s.metrics[m].p95) + "\n";
    }
  }
  std::string pairs =
      "variant,reference,kappa,pairs,reference_only_failed,variant_only_failed,both_failed,"
      "metric,diff_p05,diff_median,diff_p95,reference_better_fraction\n";
  for (const PairedDifference& p : c.pairs) {
    for (std::size_t m = 0; m < metrics.size(); ++m) {
      pairs += "\"" + p.variant + "\",\"" + p.reference + "\"," + KappaLabel(p.kappa) + "," +
               std::to_string(p.pairs) + "," + std::to_string(p.reference_only_failed) + "," +
               std::to_string(p.variant_only_failed) + "," + std::to_string(p.both_failed) +
               "," + metrics[m].name + "," + Num(p.difference[m].p05) + "," +
               Num(p.difference[m].median) + "," + Num(p.difference[m].p95) + "," +
               Num(p.reference_better[m]) + "\n";
    }
  }
  // Paired runs whose time series were recorded: (κ, ic) with at least two controllers.
  std::map<std::pair<double, int>, std::vector<const RunRow*>> by_pair;
  for (const RunRow& r : runs) {
    if (r.controller == "open_loop") continue;
    char name[32];
    std::snprintf(name, sizeof name, "run_%08lld.csv", static_cast<long long>(r.run_id));
    if (std::filesystem::exists(results / "timeseries" / name)) {
      by_pair[{r.kappa, r.ic_index}].push_back(&r);
    }
  }
  std::string ts = "kappa,ic_index,run_id,variant,controller,status\n";
  for (const auto& [key, rows] : by_pair) {
    std::set<std::string> controllers;
    for (const RunRow* r : rows) controllers.insert(r->controller);
    if (controllers.size() < 2) continue;
    for (const RunRow* r : rows) {
      ts += Num(key.first) + "," + std::to_string(key.second) + "," + std::to_string(r->run_id) +
            ",\"" + r->variant + "\"," + r->controller + "," + r->status + "\n";
    }
  }
  if (c.applies()) {
    WriteFileAtomic(out / "comparison.csv", summary);
    WriteFileAtomic(out / "comparison_pairs.csv", pairs);
    WriteFileAtomic(out / "comparison_timeseries.csv", ts);
  } else {
    for (const char* f : {"comparison.csv", "comparison_pairs.csv", "comparison_timeseries.csv"}) {
      std::error_code ec;
      std::filesystem::remove(out / f, ec);
    }
    return;
  }
  *md << "\n## Controller comparison\n\nRuns paired by initial condition and κ; each variant "
         "against its reference, the nearest ARS-LQR variant before it in the campaign file ("
      << c.reference << "). Each metric: the reference's median, the other variant's median, "
         "the paired difference (variant − reference) as median [5th, 95th percentile] over the "
         "pairs where both runs are ok, and the share of those pairs where the reference is "
         "lower (better). Metrics (docs/controller.md, \"Comparison metrics\"): J, ∫|h − h_ref|, "
         "∫|u − u_ref|, ∫δė² dt, ∫δṫ² dt, sign changes of q, total variation of δe and δt, "
         "max |α − α_trim|, max |h − h_ref|, max |u − u_ref|. comparison.csv and "
         "comparison_pairs.csv have every number.\n";
  auto median_of = [&](const std::string& variant, double kappa, std::size_t m) {
    for (const VariantSummary& s : c.summaries) {
      if (s.variant == variant && (s.kappa == kappa || (std::isnan(s.kappa) && std::isnan(kappa)))) {
        return s.metrics[m].median;
      }
    }
    return std::numeric_limits<double>::quiet_NaN();
  };
  // index.html: the all-κ pairs (or the only κ) of each variant.
  std::ostringstream h;
  h << "<h2>Controller comparison</h2>\n<p>Runs paired by initial condition and κ; each "
       "variant against the nearest ARS-LQR variant before it in the campaign file ("
    << HtmlEscape(c.reference) << "). Paired difference (variant − reference): median [5th, 95th "
       "percentile] over the pairs where both runs are ok; \"reference better\": the share of "
       "pairs where the reference is lower. Every κ: report.md and comparison_pairs.csv.</p>\n";
  for (const PairedDifference& p : c.pairs) {
    const bool only_kappa =
        std::count_if(c.pairs.begin(), c.pairs.end(),
                      [&](const PairedDifference& q) { return q.variant == p.variant; }) == 1;
    if (!std::isnan(p.kappa) && !only_kappa) continue;
    h << "<p><b>" << HtmlEscape(p.variant) << "</b> vs " << HtmlEscape(p.reference) << ", κ = "
      << KappaLabel(p.kappa) << ": " << p.pairs << " pairs both ok; failed: reference only "
      << p.reference_only_failed << ", variant only " << p.variant_only_failed << ", both "
      << p.both_failed << ".</p>\n<table><tr><th>metric</th><th>unit</th><th>"
      << HtmlEscape(p.reference) << " median</th><th>" << HtmlEscape(p.variant)
      << " median</th><th>difference median [p05, p95]</th><th>reference better</th></tr>\n";
    for (std::size_t m = 0; m < metrics.size(); ++m) {
      h << "<tr><td>" << metrics[m].name << "</td><td>" << metrics[m].unit << "</td><td>"
        << Fixed(median_of(p.reference, p.kappa, m), 4) << "</td><td>"
        << Fixed(median_of(p.variant, p.kappa, m), 4) << "</td><td>"
        << Fixed(p.difference[m].median, 3) << " [" << Fixed(p.difference[m].p05, 3) << ", "
        << Fixed(p.difference[m].p95, 3) << "]</td><td>" << Fixed(100 * p.reference_better[m], 3)
        << "%</td></tr>\n";
    }
    h << "</table>\n";
  }
  *html = h.str();
  for (const PairedDifference& p : c.pairs) {
    *md << "\n### " << p.variant << " vs " << p.reference << ", κ = " << KappaLabel(p.kappa)
        << "\n\n" << p.pairs << " pairs both ok; failed: reference only " << p.reference_only_failed
        << ", " << p.variant << " only " << p.variant_only_failed << ", both " << p.both_failed
        << ".\n\n| metric | unit | " << p.reference << " median | " << p.variant
        << " median | difference median [p05, p95] | reference better |\n|---|---|---|---|---|---|\n";
    for (std::size_t m = 0; m < metrics.size(); ++m) {
      *md << "| " << metrics[m].name << " | " << metrics[m].unit << " | "
          << Fixed(median_of(p.reference, p.kappa, m), 4) << " | "
          << Fixed(median_of(p.variant, p.kappa, m), 4) << " | "
          << Fixed(p.difference[m].median, 3) << " [" << Fixed(p.difference[m].p05, 3) << ", "
          << Fixed(p.difference[m].p95, 3) << "] | " << Fixed(100 * p.reference_better[m], 3)
          << "% |\n";
    }
  }
}

}  // namespace

ReportOutcome WriteReport(const std::filesystem::path& results, const std::filesystem::path& out,
                          double step_tolerance) {
  const ResultsReader store(results);
  ReportOutcome outcome;
  outcome.out = out;
  outcome.runs_total = store.total_runs();
  outcome.runs_done = static_cast<std::int64_t>(store.runs().size());
  outcome.partial = !store.complete();

  const std::vector<GroupEnvelope> envelopes = ComputeEnvelopes(store);
  // The step table and the stability map are about ARS-LQR designs (frozen-time certificates).
  std::vector<RunRow> lqr_runs;
  for (const RunRow& r : store.runs()) {
    if (r.controller == "ars_lqr") lqr_runs.push_back(r);
  }
  const StepTable steps = ComputeStepTable(lqr_runs, ReadTimings(results), step_tolerance);
  const ControllerComparison comparison = CompareControllers(store.runs());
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
                      "paper_J_over_N3,stable_fraction,worst_margin,worst_h_err_m,worst_u_err_mps,"
                      "mean_settling_s,redesigns_per_run,wall_ms_per_run\n";
  for (const StepRow& r : steps.rows) {
    table += "\"" + r.variant + "\"," + Num(r.kappa) + "," + std::to_string(r.steps) + "," +
             std::to_string(r.runs) + "," + Num(r.j_mean) + "," + Num(r.j_median) + "," +
             Num(r.j_p95) + "," + Num(r.j_over_n3) + "," + Num(r.j_over_best) + "," +
             (r.paper_over_n3 ? Num(*r.paper_over_n3) : "") + "," + Num(r.stable_fraction) + "," +
             Num(r.worst_margin) + "," + Num(r.worst_h_err_m) + "," + Num(r.worst_u_err_mps) + "," +
             Num(r.mean_settling_s) +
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
  outcome.figures_note.clear();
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
  md << "\nRecommendations (largest N within " << Fixed(100 * step_tolerance, 3)
     << "% of the best cost with every run stable):\n\n";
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
  std::set<std::string> no_frozen;
  for (const RunRow& r : store.runs()) {
    if (r.controller == "an_ndi") no_frozen.insert(r.variant);
  }
  if (!no_frozen.empty()) {
    md << "\nNot in the envelopes, clouds, step table or stability map:";
    for (const std::string& v : no_frozen) md << " " << v;
    md << " (AN-NDI: it has no frozen-time linear design, so there are no closed-loop "
          "eigenvalues, Λ or certificates to show; see the controller comparison).\n";
  }
  md << "\nQuantiles: exact (nearest rank) while a cell holds at most 512 runs, else a "
        "deterministic compactor summary with rank error below n·⌈log2(n/512)⌉/512 "
        "(docs/report.md). Figures: figures/*.svg and *.pdf, and index.html.\n";

  // Clouds, hulls, the stability map.
  // The run length, for the time windows: the last frozen time plus one redesign interval.
  double t_end = 0.0;
  for (const GroupEnvelope& g : envelopes) {
    const std::size_t n = g.rows.size();
    if (n >= 2) t_end = std::max(t_end, 2 * g.rows[n - 1].t - g.rows[n - 2].t);
  }
  const std::vector<GroupCloud> clouds = ComputeClouds(store, t_end > 0 ? t_end : 1.0);
  std::string hulls = "variant,kappa,steps,loop,kind,window,vertex,re,im\n";
  std::string cloud_pts = "variant,kappa,steps,loop,kind,re,im\n";
  std::string hull_summary =
      "variant,kappa,steps,loop,kind,window,points,vertices,rightmost_re,rightmost_im,"
      "least_damped_re,least_damped_im,least_damping,hull_area,alpha_shape_area,far_from_convex\n";
  std::string alpha_edges = "variant,kappa,steps,loop,kind,edge,re0,im0,re1,im1\n";
  for (const GroupCloud& g : clouds) {
    const std::string head = "\"" + g.key.variant + "\"," + Num(g.key.kappa) + "," +
                             std::to_string(g.key.steps) + "," + std::to_string(g.key.loop) + "," +
                             (g.closed ? "closed" : "open");
    for (const CloudHull& h : g.hulls) {
      for (std::size_t i = 0; i < h.vertices.size(); ++i) {
        hulls += head + "," + h.window + "," + std::to_string(i) + "," + Num(h.vertices[i].real()) +
                 "," + Num(h.vertices[i].imag()) + "\n";
      }
      hull_summary += head + "," + h.window + "," + std::to_string(h.points) + "," +
                      std::to_string(h.vertices.size()) + "," + Num(h.rightmost.real()) + "," +
                      Num(h.rightmost.imag()) + "," + Num(h.least_damped.real()) + "," +
                      Num(h.least_damped.imag()) + "," + Num(h.least_damping) + "," +
                      (h.window == "all" ? Num(g.hull_area) + "," + Num(g.alpha.area) + "," +
                                               (g.far_from_convex ? "1" : "0")
                                         : std::string(",,")) +
                      "\n";
    }
    for (const std::complex<double>& z : g.sample) {
      cloud_pts += head + "," + Num(z.real()) + "," + Num(z.imag()) + "\n";
    }
    if (g.far_from_convex) {
      for (std::size_t i = 0; i < g.alpha.edges.size(); ++i) {
        const auto& [a, b] = g.alpha.edges[i];
        alpha_edges += head + "," + std::to_string(i) + "," + Num(a.real()) + "," + Num(a.imag()) +
                       "," + Num(b.real()) + "," + Num(b.imag()) + "\n";
      }
    }
  }
  static const char* kDimNames[kNumIcDims] = {"dh_m", "du_mps", "dalpha_or_dw", "dq_rad_s",
                                              "dtheta_rad"};
  std::string ic_points =
      "variant,kappa,steps,run_id,ic_index,dh_m,du_mps,dalpha_or_dw,dq_rad_s,dtheta_rad,stable\n";
  for (const RunRow& r : lqr_runs) {
    ic_points += "\"" + r.variant + "\"," + Num(r.kappa) + "," + std::to_string(r.steps) + "," +
                 std::to_string(r.run_id) + "," + std::to_string(r.ic_index);
    for (double d : r.delta) ic_points += "," + Num(d);
    ic_points += IsStableRun(r) ? ",1\n" : ",0\n";
  }
  std::string stability = "variant,kappa,steps,x_name,y_name,vertex,x,y\n";
  for (const StabilityHull& h : ComputeStabilityMap(lqr_runs)) {
    for (std::size_t i = 0; i < h.vertices.size(); ++i) {
      stability += "\"" + h.variant + "\"," + Num(h.kappa) + "," + std::to_string(h.steps) + "," +
                   kDimNames[h.x_dim] + "," + kDimNames[h.y_dim] + "," + std::to_string(i) + "," +
                   Num(h.vertices[i].real()) + "," + Num(h.vertices[i].imag()) + "\n";
    }
  }
  WriteFileAtomic(out / "hulls.csv", hulls);
  WriteFileAtomic(out / "hull_summary.csv", hull_summary);
  WriteFileAtomic(out / "clouds.csv", cloud_pts);
  WriteFileAtomic(out / "alpha_shapes.csv", alpha_edges);
  WriteFileAtomic(out / "ic_points.csv", ic_points);
  WriteFileAtomic(out / "stability_hulls.csv", stability);
  WriteFileAtomic(out / "envelopes.csv", env);
  WriteFileAtomic(out / "groups.csv", groups);
  WriteFileAtomic(out / "step_table.csv", table);
  WriteFileAtomic(out / "recommendations.csv", recs);
  std::string comparison_html;
  AppendComparison(comparison, store.runs(), results, &md, &comparison_html, out);
  WriteFileAtomic(out / "report.md", md.str());

  // Figures: drawn by tools/report_figures.py from the CSV tables above (it computes nothing).
  outcome.figures_note = DrawFigures(results, out);
  WriteHtml(results, out, outcome, steps, envelopes, statuses, comparison_html);
  return outcome;
}

}  // namespace icestab
