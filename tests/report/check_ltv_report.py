#!/usr/bin/python3
# SPDX-License-Identifier: GPL-3.0-or-later
"""Check the report's "Frozen time against time-varying" sections, the step table's
time-varying columns and the recommendation's report.require_ltv_certificate (docs/report.md)
against an independent computation from the store's runs.csv and campaign.toml (numpy and
tomllib; nothing of icestab's code).

    /usr/bin/python3 tests/report/check_ltv_report.py RESULTS_DIR REPORT_DIR [--tolerance 0.02]

Recomputes, per group (variant, κ, N) of ARS-LQR runs: the runs with the analysis and those
certified (ltv_certified = "true"), the share certified over all runs, the runs whose every
frozen-time certificate holds (min_certificate_margin > 0 and min_true_certificate_margin > 0),
the largest ltv_rate_bound (first run on ties) with its ltv_bound_constant, the largest
ltv_max_window_growth with its run and ltv_max_window_t_s, and the runs whose verdicts disagree
(frozen holds and ltv_certified = "false"; ltv_certified = "true" and some frozen margin ≤ 0).
Compares them with ltv_groups.csv, ltv_disagreements.csv (every row, in order), the tables of
report.md (displayed: 4 significant digits, "n/runs", percentages), step_table.csv's
ltv_certified_fraction, worst_ltv_rate_bound, worst_ltv_window_growth, and recommendations.csv
(the largest N whose runs are all stable — status ok, min_certificate_margin > 0 — with paired
mean J/J(best) ≤ 1 + tolerance, and, when campaign.toml's [report] require_ltv_certificate is
true, all certified). Exit 0 when everything agrees, 1 with every disagreement listed.
"""

import collections
import csv
import math
import os
import sys
import tomllib

import numpy as np

GROUPS_HEADING = "## Frozen time against time-varying"
LIST_HEADING = "## Frozen-time certificates hold, time-varying one does not (and the reverse)"
SHOWN_ROWS = 40

problems = []


def fail(message):
    problems.append(message)


def read_csv(path):
    with open(path, newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


def num(s):
    return float(s) if s != "" else math.nan


def same(a, b):
    return a == b or (math.isnan(a) and math.isnan(b))


def shown(x):
    return f"{x:.4g}" if math.isfinite(x) else "—"


def markdown_rows(md, heading):
    if heading not in md:
        return None
    body = md.split(heading, 1)[1].split("\n## ", 1)[0]
    rows = [line for line in body.splitlines() if line.startswith("|")]
    return [[c.strip() for c in r.strip("|").split(" |")] for r in rows[2:]]


def first_max(runs, column):
    """(value, run) of the largest finite-or-inf non-NaN value of `column`, first on ties."""
    values = np.array([num(r[column]) for r in runs])
    ok = ~np.isnan(values)
    if not ok.any():
        return math.nan, None
    i = int(np.flatnonzero(values == np.max(values[ok]))[0])
    return float(values[i]), runs[i]


def frozen_verdict(r):
    b, t = num(r["min_certificate_margin"]), num(r["min_true_certificate_margin"])
    if b <= 0 or t <= 0:
        return "fails"
    if b > 0 and t > 0:
        return "holds"
    return "none"


def main():
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    tolerance = 0.02
    if "--tolerance" in sys.argv:
        tolerance = float(sys.argv[sys.argv.index("--tolerance") + 1])
        args.remove(sys.argv[sys.argv.index("--tolerance") + 1])
    results, report = args
    runs = [r for r in read_csv(os.path.join(results, "runs.csv")) if r["controller"] == "ars_lqr"]
    runs.sort(key=lambda r: int(r["run_id"]))
    with open(os.path.join(results, "campaign.toml"), "rb") as f:
        require = bool(tomllib.load(f).get("report", {}).get("require_ltv_certificate", False))
    groups = collections.defaultdict(list)
    for r in runs:
        groups[(r["variant"], float(r["kappa"]), int(r["steps"]))].append(r)
    keys = sorted(groups)

    # Per group, recomputed.
    expect = {}
    holds_list, reverse_list = [], []
    for k in keys:
        g = groups[k]
        with_ltv = [r for r in g if r["ltv_certified"] != ""]
        certified = sum(r["ltv_certified"] == "true" for r in g)
        rate, rate_run = first_max(with_ltv, "ltv_rate_bound")
        growth, growth_run = first_max(with_ltv, "ltv_max_window_growth")
        fh = [r for r in with_ltv if frozen_verdict(r) == "holds" and r["ltv_certified"] == "false"]
        lh = [r for r in with_ltv if frozen_verdict(r) == "fails" and r["ltv_certified"] == "true"]
        holds_list += fh
        reverse_list += lh
        expect[k] = dict(
            runs=len(g), ltv_computed=len(with_ltv), ltv_certified=certified,
            certified_share=certified / len(g),
            frozen_held=sum(frozen_verdict(r) == "holds" for r in g),
            worst_rate_bound=rate,
            worst_rate_run=None if rate_run is None else int(rate_run["run_id"]),
            worst_rate_bound_constant=math.nan if rate_run is None else num(rate_run["ltv_bound_constant"]),
            worst_window_growth=growth,
            worst_window_run=None if growth_run is None else int(growth_run["run_id"]),
            worst_window_t_s=math.nan if growth_run is None else num(growth_run["ltv_max_window_t_s"]),
            frozen_holds_ltv_fails=len(fh), ltv_holds_frozen_fails=len(lh))

    # ltv_groups.csv
    rows = read_csv(os.path.join(report, "ltv_groups.csv"))
    if [(r["variant"], float(r["kappa"]), int(r["steps"])) for r in rows] != keys:
        fail(f"ltv_groups.csv: groups {[(r['variant'], r['kappa'], r['steps']) for r in rows]}, expected {keys}")
    for r in rows:
        k = (r["variant"], float(r["kappa"]), int(r["steps"]))
        if k not in expect:
            continue
        for name, want in expect[k].items():
            got = r[name]
            if isinstance(want, int) or want is None:
                ok = (got == "" and want is None) or (got != "" and want is not None and int(got) == want)
            else:
                ok = same(num(got), want)
            if not ok:
                fail(f"ltv_groups.csv {k} {name}: {got}, expected {want}")
    print(f"ltv_groups.csv: {len(rows)} groups, every cell as recomputed")

    # ltv_disagreements.csv: frozen holds first, then the reverse, each in run id order.
    listed = [("frozen_holds_ltv_fails", r) for r in sorted(holds_list, key=lambda r: int(r["run_id"]))]
    listed += [("ltv_holds_frozen_fails", r) for r in sorted(reverse_list, key=lambda r: int(r["run_id"]))]
    rows = read_csv(os.path.join(report, "ltv_disagreements.csv"))
    if len(rows) != len(listed):
        fail(f"ltv_disagreements.csv: {len(rows)} rows, expected {len(listed)}")
    cols = ["min_certificate_margin", "min_true_certificate_margin", "ltv_rate_bound",
            "ltv_bound_constant", "ltv_max_window_growth", "ltv_max_window_t_s", "ltv_growth_exponent"]
    for got, (what, r) in zip(rows, listed):
        if got["disagreement"] != what or got["run_id"] != r["run_id"] or got["variant"] != r["variant"] \
                or float(got["kappa"]) != float(r["kappa"]) or got["steps"] != r["steps"] \
                or got["ic_index"] != r["ic_index"] or got["status"] != r["status"]:
            fail(f"ltv_disagreements.csv: row {dict(got)} is not run {r['run_id']} ({what})")
        for c in cols:
            if not same(num(got[c]), num(r[c])):
                fail(f"ltv_disagreements.csv run {r['run_id']} {c}: {got[c]}, runs.csv {r[c]}")
    print(f"ltv_disagreements.csv: {len(holds_list)} runs frozen holds / LTV not, "
          f"{len(reverse_list)} the reverse, as recomputed")

    # report.md's tables.
    md = open(os.path.join(report, "report.md"), encoding="utf-8").read()
    shown_groups = markdown_rows(md, GROUPS_HEADING)
    if shown_groups is None:
        fail("report.md has no Frozen time against time-varying section")
    else:
        for cells, k in zip(shown_groups, keys):
            e = expect[k]
            want = [k[0], shown(k[1]), str(k[2]), str(e["runs"]),
                    f"{e['ltv_certified']}/{e['runs']}", shown(100 * e["certified_share"]) + "%",
                    f"{e['frozen_held']}/{e['runs']}", shown(e["worst_rate_bound"]),
                    shown(e["worst_rate_bound_constant"]),
                    "—" if e["worst_window_run"] is None else
                    f"{shown(e['worst_window_growth'])} (run {e['worst_window_run']} @ {shown(e['worst_window_t_s'])})",
                    str(e["frozen_holds_ltv_fails"]), str(e["ltv_holds_frozen_fails"])]
            if cells != want:
                fail(f"report.md group {k}: {cells}, expected {want}")
        if len(shown_groups) != len(keys):
            fail(f"report.md: {len(shown_groups)} group rows, expected {len(keys)}")
    shown_list = markdown_rows(md, LIST_HEADING)
    if shown_list is None and listed:
        fail("report.md has no list of disagreeing runs")
    elif listed:
        want_ids = [r["run_id"] for _, r in listed[:SHOWN_ROWS]]
        if [c[1] for c in shown_list] != want_ids:
            fail(f"report.md disagreeing runs {[c[1] for c in shown_list]}, expected {want_ids}")
        for cells, (_, r) in zip(shown_list, listed):
            want = [shown(num(r["ltv_rate_bound"])), shown(num(r["ltv_bound_constant"])),
                    shown(num(r["ltv_max_window_growth"])), shown(num(r["ltv_max_window_t_s"]))]
            if cells[9:13] != want:
                fail(f"report.md run {r['run_id']}: r, c, growth, start {cells[9:13]}, expected {want}")
        if len(listed) > SHOWN_ROWS and f"of {len(listed)} runs" not in md:
            fail("report.md does not say the list is cut")
    elif "None: every run with both verdicts has the same one." not in md:
        fail("report.md does not say that no run's verdicts disagree")
    print("report.md: the group table and the list of disagreeing runs as recomputed")

    # The step table's time-varying columns.
    for r in read_csv(os.path.join(report, "step_table.csv")):
        k = (r["variant"], float(r["kappa"]), int(r["steps"]))
        e = expect[k]
        want_share = e["certified_share"] if e["ltv_computed"] else math.nan
        for name, want in (("ltv_certified_fraction", want_share),
                           ("worst_ltv_rate_bound", e["worst_rate_bound"]),
                           ("worst_ltv_window_growth", e["worst_window_growth"])):
            if not same(num(r[name]), want):
                fail(f"step_table.csv {k} {name}: {r[name]}, expected {want}")
    print("step_table.csv: certified share, worst r and worst window growth per N as recomputed")

    # The recommendation.
    recs = {(r["variant"], float(r["kappa"])): r for r in read_csv(os.path.join(report, "recommendations.csv"))}
    for vk in sorted({k[:2] for k in keys}):
        by_n = {k[2]: groups[k] for k in keys if k[:2] == vk}
        means = {n: np.mean([float(r["cost_J"]) for r in g]) for n, g in by_n.items()}
        best = min(sorted(by_n), key=lambda n: means[n])
        best_j = {r["ic_index"]: float(r["cost_J"]) for r in by_n[best]}
        plain = required = 0
        for n in sorted(by_n):
            g = by_n[n]
            ratio = np.mean([float(r["cost_J"]) / best_j[r["ic_index"]] for r in g
                             if best_j.get(r["ic_index"], 0) > 0])
            stable = all(r["status"] == "ok" and num(r["min_certificate_margin"]) > 0 for r in g)
            if stable and ratio <= 1 + tolerance:
                plain = n
                if all(r["ltv_certified"] == "true" for r in g):
                    required = n
        want = required if require else plain
        got = recs[vk]
        if int(got["recommended_steps"]) != want:
            fail(f"recommendations.csv {vk}: N = {got['recommended_steps']}, expected {want} "
                 f"(require_ltv_certificate = {require})")
        if require and want == 0 and "no step" not in got["reason"]:
            fail(f"recommendations.csv {vk}: no N qualifies but the reason is {got['reason']!r}")
        if require and "require_ltv_certificate" not in got["reason"] and "time-varying" not in got["reason"]:
            fail(f"recommendations.csv {vk}: the reason does not name the requirement: {got['reason']!r}")
        if require and plain != want and f"N = {plain}" not in got["reason"]:
            fail(f"recommendations.csv {vk}: the reason does not give N = {plain} without the requirement")
        print(f"recommendation {vk}: N = {want} (require_ltv_certificate = {require}; without: N = {plain})")
    if require and "report.require_ltv_certificate" not in md.split("## Stability envelopes")[0]:
        fail("report.md's recommendations do not say the certificate is required")

    for p in problems:
        print("FAIL:", p, file=sys.stderr)
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
