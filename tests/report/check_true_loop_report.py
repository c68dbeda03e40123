#!/usr/bin/python3
# SPDX-License-Identifier: GPL-3.0-or-later
"""Check the report's true-loop sections (docs/report.md, "True loop") against an independent
computation from the store's runs.csv and manifest.json (numpy; nothing of icestab's code).

    /usr/bin/python3 tests/report/check_true_loop_report.py RESULTS_DIR REPORT_DIR

Recomputes, per group (variant, κ, N) of ARS-LQR runs, the believed and true max abscissa and
min certificate margin, the runs held and failed and the run of least true margin; the design
model families (manifest entries equal but for name, first_run_id and design_model; named by
the common prefix of their names before a '.') with their exact variant, the runs paired by (initial
condition, κ, N), J/J_exact and max|h − h_ref| − exact's (nearest-rank median: numpy's
"inverted_cdf" quantile; max), the failure counts; and the groups whose believed certificate
holds for all runs while the true one fails for some. Compares them with true_vs_believed.csv,
design_model_penalty.csv, believed_holds_true_fails.csv and with the tables of report.md (the
displayed numbers: 4 significant digits, "—" when not finite). Prints what it checked; exit 0
when everything agrees, 1 with every disagreement listed.
"""

import collections
import csv
import json
import math
import os
import sys

import numpy as np

TRUE_HEADING = "## True loop beside the believed one"
PENALTY_HEADING = "## Design model against the exact one"
HOLDS_HEADING = "## Believed certificate holds, true one fails"

problems = []


def fail(message):
    problems.append(message)


def read_csv(path):
    with open(path, newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


def same(a, b):
    """Equal doubles, NaN equal to NaN (the CSVs hold shortest round-trip values)."""
    return a == b or (math.isnan(a) and math.isnan(b))


def shown(x):
    """A number as report.md displays it: 4 significant digits (C's %.4g), "—" if not finite."""
    return f"{x:.4g}" if math.isfinite(x) else "—"


def nanmax(a):
    a = np.asarray(a, dtype=float)
    return float(np.nanmax(a)) if np.any(~np.isnan(a)) else math.nan


def nanmin(a):
    a = np.asarray(a, dtype=float)
    return float(np.nanmin(a)) if np.any(~np.isnan(a)) else math.nan


def nearest_rank_median(a):
    """The ⌈n/2⌉-th smallest: numpy's inverted-CDF quantile (the smallest value whose empirical
    CDF reaches 1/2)."""
    if not a:
        return math.nan
    return float(np.quantile(np.asarray(a, dtype=float), 0.5, method="inverted_cdf"))


def markdown_rows(md, heading):
    """The rows (lists of cell texts) of the first pipe table after `heading` in report.md,
    before the next heading; None when the heading is absent."""
    if heading not in md:
        return None
    body = md.split(heading, 1)[1].split("\n## ", 1)[0]
    rows = [line for line in body.splitlines() if line.startswith("|")]
    return [[c.strip() for c in r.strip("|").split(" |")] for r in rows[2:]]


def expected_groups(runs):
    """Per (variant, κ, N): the believed and true certificate, as true_vs_believed.csv."""
    by_group = collections.OrderedDict()
    for r in runs:
        by_group.setdefault((r["variant"], float(r["kappa"]), int(r["steps"])), []).append(r)
    out = {}
    for key, rows in by_group.items():
        col = lambda name: np.array([float(r[name]) for r in rows])  # noqa: E731
        bm, tm = col("min_certificate_margin"), col("min_true_certificate_margin")
        worst = int(np.nanargmin(tm)) if np.any(~np.isnan(tm)) else None
        out[key] = {
            "runs": len(rows),
            "believed_max_cl_abscissa": nanmax(col("max_cl_abscissa")),
            "true_max_cl_abscissa": nanmax(col("max_true_cl_abscissa")),
            "believed_min_certificate_margin": nanmin(bm),
            "true_min_certificate_margin": nanmin(tm),
            "believed_held": int(np.sum(bm > 0)), "believed_failed": int(np.sum(bm <= 0)),
            "true_held": int(np.sum(tm > 0)), "true_failed": int(np.sum(tm <= 0)),
            "true_worst_run": int(rows[worst]["run_id"]) if worst is not None else None,
            "true_worst_ic": int(rows[worst]["ic_index"]) if worst is not None else None,
        }
    return out


def expected_penalties(runs, variants):
    """(rows keyed (variant, κ), stems without an exact variant)."""
    families = collections.OrderedDict()
    for v in variants:
        if v.get("controller") != "ars_lqr":
            continue
        rest = {k: x for k, x in v.items() if k not in ("name", "first_run_id", "design_model")}
        families.setdefault(json.dumps(rest, sort_keys=True), []).append(v)
    by_variant = collections.defaultdict(list)
    for r in runs:
        by_variant[r["variant"]].append(r)
    rows, no_exact = {}, []
    for members in families.values():
        if all(m["design_model"] == members[0]["design_model"] for m in members):
            continue
        common = os.path.commonprefix([m["name"] for m in members])
        stem = (common.rsplit(".", 1)[0] if "." in common.lstrip(".")
                else " / ".join(m["name"] for m in members))
        exact = [m for m in members if m["design_model"]["ice"] == "exact"
                 and m["design_model"]["kappa_factor"] == 1 and m["design_model"]["delay_s"] == 0]
        exact.sort(key=lambda m: m["design_model"].get("aero") != "nominal")  # stable
        if not exact:
            no_exact.append(stem)
            continue
        ref = {(int(r["ic_index"]), float(r["kappa"]), int(r["steps"])): r
               for r in by_variant[exact[0]["name"]]}
        for m in members:
            if m is exact[0]:
                continue
            acc = collections.OrderedDict()
            for r in by_variant[m["name"]]:
                e = ref.get((int(r["ic_index"]), float(r["kappa"]), int(r["steps"])))
                if e is None:
                    continue
                a = acc.setdefault(float(r["kappa"]), {"ratio": [], "dh": [], "exact_only": 0,
                                                       "variant_only": 0, "both": 0})
                ok, eok = r["status"] == "ok", e["status"] == "ok"
                if ok and eok:
                    a["ratio"].append(float(r["cost_J"]) / float(e["cost_J"]))
                    a["dh"].append(float(r["max_abs_h_err_m"]) - float(e["max_abs_h_err_m"]))
                elif eok:
                    a["exact_only"] += 1
                elif ok:
                    a["variant_only"] += 1
                else:
                    a["both"] += 1
            for kappa, a in acc.items():
                rows[(m["name"], kappa)] = {
                    "exact_variant": exact[0]["name"], "ice": m["design_model"]["ice"],
                    "pairs": len(a["ratio"]),
                    "J_ratio_median": nearest_rank_median(a["ratio"]),
                    "J_ratio_max": max(a["ratio"]) if a["ratio"] else math.nan,
                    "h_err_excess_median_m": nearest_rank_median(a["dh"]),
                    "h_err_excess_max_m": max(a["dh"]) if a["dh"] else math.nan,
                    "exact_ok_variant_failed": a["exact_only"],
                    "variant_ok_exact_failed": a["variant_only"], "both_failed": a["both"]}
    return rows, no_exact


def compare(what, got, want, float_keys, int_keys, tol=0.0):
    for k in float_keys:
        g, w = float(got[k]), want[k]
        ok = same(g, w) if tol == 0.0 else (same(g, w) or abs(g - w) <= tol * max(1.0, abs(w)))
        if not ok:
            fail(f"{what} {k}: report {g!r}, runs.csv gives {w!r}")
    for k in int_keys:
        w = want[k]
        g = int(got[k]) if got[k] != "" else None
        if g != w:
            fail(f"{what} {k}: report {got[k]!r}, runs.csv gives {w!r}")


def check_groups(report, md, groups):
    csv_rows = read_csv(os.path.join(report, "true_vs_believed.csv"))
    got = {(r["variant"], float(r["kappa"]), int(r["steps"])): r for r in csv_rows}
    if set(got) != set(groups):
        fail(f"true_vs_believed.csv groups {sorted(got)} != runs.csv groups {sorted(groups)}")
    floats = ["believed_max_cl_abscissa", "true_max_cl_abscissa",
              "believed_min_certificate_margin", "true_min_certificate_margin"]
    ints = ["runs", "believed_held", "believed_failed", "true_held", "true_failed",
            "true_worst_run", "true_worst_ic"]
    for key, want in groups.items():
        if key in got:
            compare(f"true_vs_believed.csv {key}", got[key], want, floats, ints)
    md_rows = markdown_rows(md, TRUE_HEADING)
    if md_rows is None:
        fail(f"report.md has no '{TRUE_HEADING}' section")
        return
    for (variant, kappa, steps), want in groups.items():
        cells = [variant, shown(kappa), str(steps), str(want["runs"])] + [
            shown(want[k]) for k in floats] + [
            f"{want['believed_held']}/{want['runs']}", f"{want['true_held']}/{want['runs']}",
            f"{want['true_worst_run']} ({want['true_worst_ic']})"
            if want["true_worst_run"] is not None else "—"]
        if cells not in md_rows:
            fail(f"report.md's true-loop table has no row {cells} (rows: {md_rows})")


def check_holds(report, md, groups):
    want = {k: g for k, g in groups.items()
            if g["believed_held"] == g["runs"] and g["true_failed"] > 0}
    got = {(r["variant"], float(r["kappa"]), int(r["steps"])): r
           for r in read_csv(os.path.join(report, "believed_holds_true_fails.csv"))}
    if set(got) != set(want):
        fail(f"believed_holds_true_fails.csv groups {sorted(got)} != expected {sorted(want)}")
    for key, g in want.items():
        if key in got:
            row = dict(g, worst_run_id=g["true_worst_run"], worst_ic_index=g["true_worst_ic"],
                       worst_true_certificate_margin=g["true_min_certificate_margin"])
            compare(f"believed_holds_true_fails.csv {key}", got[key], row,
                    ["worst_true_certificate_margin", "believed_min_certificate_margin"],
                    ["runs", "true_failed", "worst_run_id", "worst_ic_index"])
    if HOLDS_HEADING not in md:
        fail(f"report.md has no '{HOLDS_HEADING}' section")
        return
    section = md.split(HOLDS_HEADING, 1)[1].split("\n## ", 1)[0]
    if not want and "None:" not in section:
        fail("no group holds believed and fails true, but report.md does not say None")
    md_rows = markdown_rows(md, HOLDS_HEADING) or []
    for (variant, kappa, steps), g in want.items():
        cells = [variant, shown(kappa), str(steps), str(g["runs"]), str(g["true_failed"]),
                 str(g["true_worst_run"]), str(g["true_worst_ic"]),
                 shown(g["true_min_certificate_margin"]),
                 shown(g["believed_min_certificate_margin"])]
        if cells not in md_rows:
            fail(f"report.md's believed-holds table has no row {cells} (rows: {md_rows})")
    return len(want)


def check_penalties(report, md, penalties, no_exact):
    path = os.path.join(report, "design_model_penalty.csv")
    if not penalties and not no_exact:
        if os.path.exists(path) or PENALTY_HEADING in md:
            fail("no design-model family, but the report has a design-model section")
        return
    if PENALTY_HEADING not in md:
        fail(f"report.md has no '{PENALTY_HEADING}' section")
        return
    got = {(r["variant"], float(r["kappa"])): r for r in read_csv(path)}
    if set(got) != set(penalties):
        fail(f"design_model_penalty.csv rows {sorted(got)} != expected {sorted(penalties)}")
    floats = ["J_ratio_median", "J_ratio_max", "h_err_excess_median_m", "h_err_excess_max_m"]
    ints = ["pairs", "exact_ok_variant_failed", "variant_ok_exact_failed", "both_failed"]
    md_rows = markdown_rows(md, PENALTY_HEADING) or []
    for key, want in penalties.items():
        if key not in got:
            continue
        # J/J_exact is one division on each side: equal to the last bit, a 1e-12 allowance.
        compare(f"design_model_penalty.csv {key}", got[key], want, floats, ints, tol=1e-12)
        if got[key]["exact_variant"] != want["exact_variant"]:
            fail(f"{key}: against {got[key]['exact_variant']}, expected {want['exact_variant']}")
        if not got[key]["design_model"].startswith("ice " + want["ice"]):
            fail(f"{key}: design model {got[key]['design_model']!r}, expected ice {want['ice']}")
        cells = [key[0], want["exact_variant"], got[key]["design_model"], shown(key[1]),
                 str(want["pairs"])] + [shown(want[k]) for k in floats] + [
                 str(want[k]) for k in ints[1:]]
        if cells not in md_rows:
            fail(f"report.md's design-model table has no row {cells} (rows: {md_rows})")
    section = md.split(PENALTY_HEADING, 1)[1].split("\n## ", 1)[0]
    for stem in no_exact:
        if f"{stem}: no variant with the exact design model" not in section:
            fail(f"report.md does not say that {stem} has no exact design model")


def main(argv):
    if len(argv) != 3:
        print(__doc__.strip(), file=sys.stderr)
        return 2
    results, report = argv[1], argv[2]
    runs = [r for r in read_csv(os.path.join(results, "runs.csv")) if r["controller"] == "ars_lqr"]
    with open(os.path.join(results, "manifest.json"), encoding="utf-8") as f:
        variants = json.load(f)["variants"]
    with open(os.path.join(report, "report.md"), encoding="utf-8") as f:
        md = f.read()
    differs = any(
        not same(float(r["max_true_cl_abscissa"]), float(r["max_cl_abscissa"])) or
        not same(float(r["min_true_certificate_margin"]), float(r["min_certificate_margin"]))
        for r in runs)
    if not differs:
        fail(f"{results}: every run's true loop equals its believed one; nothing to check")
    groups = expected_groups(runs)
    check_groups(report, md, groups)
    holding = check_holds(report, md, groups)
    penalties, no_exact = expected_penalties(runs, variants)
    check_penalties(report, md, penalties, no_exact)
    for p in problems:
        print("FAIL: " + p, file=sys.stderr)
    if problems:
        return 1
    print(f"{report}: {len(groups)} groups true beside believed, {holding} believed-holds-true-"
          f"fails, {len(penalties)} design-model penalty rows, {len(no_exact)} stems without an "
          f"exact design: all agree with runs.csv")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
