#!/usr/bin/python3
# SPDX-License-Identifier: GPL-3.0-or-later
"""The robustness tables of docs/validation.md, "Issue 13", from icestab's outputs.

DIR is either a campaign store (DIR/runs.csv; campaigns/robustness/ice_knowledge.toml,
dispersions.toml) or the output of `icestab simulate` (DIR/<scenario>/summary.json and
frozen.csv; campaigns/robustness/design_model_fig11_fig12.toml). Variants and scenarios are
named <flight>.<label>; the reference of a flight is its `exact` variant (else `nominal`, else
its first).

Campaign store: per flight and label, and per κ, as a Markdown table (one row per flight and
label, the κ values side by side; --long: one row per flight, label and κ):

  runs ok          runs with status ok / runs
  median J/J_ref   median over initial conditions of J(label, ic)/J(ref, ic), the reference
                   being the flight's reference variant, same κ and N, paired by ic_index; only
                   pairs where both runs are ok
                   (np.median: the mean of the two middle values for an even count)
  p05, p95         nearest-rank 5th and 95th percentiles of the same ratios
  true fails, believed holds
                   share of runs whose true certificate fails (min_true_certificate_margin
                   ≤ 0) while the believed one holds (min_certificate_margin > 0), over all
                   runs with both margins finite (whatever their status)
  true unstable    runs whose true frozen-time loop had Re λ > 0 at some redesign
                   (max_true_cl_abscissa > 0)
  worst true margin
                   the smallest min_true_certificate_margin over those runs (1/s)

Scenario output: one row per scenario: status, J, J/J_ref, max |h − h_ref|, final h − h_ref
and u − u_ref (summary.json), the believed and true certificate margins, smallest over the run
(summary.json) and at the last redesign (frozen.csv).

Usage: /usr/bin/python3 tools/robustness_table.py DIR [--long] [--csv FILE]
Nothing here is tuned; the numbers are icestab's.
"""

import argparse
import csv
import json
import math
import os
import sys
from collections import OrderedDict

import numpy as np

REFERENCE_LABELS = ("exact", "nominal")


def read_runs(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def split_variant(name):
    flight, _, label = name.partition(".")
    return (flight, label) if label else ("", name)


def nearest_rank(values, p):
    """The nearest-rank p-quantile (0 < p ≤ 1) of a sorted list."""
    k = max(1, math.ceil(p * len(values)))
    return values[k - 1]


def number(row, key):
    try:
        return float(row[key])
    except (KeyError, ValueError):
        return math.nan


def table(rows):
    # Variants in run-id order (the campaign file's), then κ in increasing order.
    rows = sorted(rows, key=lambda r: int(r["run_id"]))
    labels = OrderedDict()  # flight -> [labels in order]
    for r in rows:
        flight, label = split_variant(r["variant"])
        labels.setdefault(flight, [])
        if label not in labels[flight]:
            labels[flight].append(label)
    by_key = {}  # (flight, label, kappa, steps) -> {ic: row}
    for r in rows:
        flight, label = split_variant(r["variant"])
        key = (flight, label, float(r["kappa"]), int(r["steps"]))
        by_key.setdefault(key, {})[int(r["ic_index"])] = r
    kappas = sorted({(k[2], k[3]) for k in by_key})
    out = []
    for flight, flight_labels in labels.items():
        ref = next((l for l in REFERENCE_LABELS if l in flight_labels), flight_labels[0])
        for label in flight_labels:
            for kappa, steps in kappas:
                runs = by_key.get((flight, label, kappa, steps))
                if not runs:
                    continue
                refs = by_key.get((flight, ref, kappa, steps), {})
                ok = sum(r["status"] == "ok" for r in runs.values())
                ratios = []
                for ic, r in runs.items():
                    q = refs.get(ic)
                    if q is None or r["status"] != "ok" or q["status"] != "ok":
                        continue
                    ratios.append(number(r, "cost_J") / number(q, "cost_J"))
                ratios.sort()
                believed = [number(r, "min_certificate_margin") for r in runs.values()]
                true = [number(r, "min_true_certificate_margin") for r in runs.values()]
                both = [(b, t) for b, t in zip(believed, true)
                        if math.isfinite(b) and math.isfinite(t)]
                fails = sum(b > 0.0 and t <= 0.0 for b, t in both)
                unstable = sum(number(r, "max_true_cl_abscissa") > 0.0 for r in runs.values())
                out.append(OrderedDict([
                    ("flight", flight),
                    ("label", label),
                    ("reference", ref),
                    ("kappa", kappa),
                    ("steps", steps),
                    ("runs", len(runs)),
                    ("ok", ok),
                    ("pairs", len(ratios)),
                    ("median_J_ratio", float(np.median(ratios)) if ratios else math.nan),
                    ("p05_J_ratio", nearest_rank(ratios, 0.05) if ratios else math.nan),
                    ("p95_J_ratio", nearest_rank(ratios, 0.95) if ratios else math.nan),
                    ("margin_runs", len(both)),
                    ("true_fails_believed_holds", fails),
                    ("true_unstable", unstable),
                    ("worst_true_margin", min(t for _, t in both) if both else math.nan),
                    ("worst_believed_margin", min(b for b, _ in both) if both else math.nan),
                ]))
    return out


def share(e):
    n = e["margin_runs"]
    return f"{100.0 * e['true_fails_believed_holds'] / n:.0f} %" if n else "—"


def markdown_long(entries):
    lines = [
        "| flight | variant | κ | runs ok | median J/J_ref [p05, p95] | "
        "true fails, believed holds | true unstable | worst true margin (1/s) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for e in entries:
        lines.append(
            f"| {e['flight']} | {e['label']} | {e['kappa']:g} | {e['ok']}/{e['runs']} | "
            f"{e['median_J_ratio']:.3f} [{e['p05_J_ratio']:.3f}, {e['p95_J_ratio']:.3f}] | "
            f"{share(e)} ({e['true_fails_believed_holds']}/{e['margin_runs']}) | "
            f"{e['true_unstable']} | {e['worst_true_margin']:.3g} |")
    return "\n".join(lines)


def markdown_wide(entries):
    groups = OrderedDict()
    for e in entries:
        groups.setdefault((e["flight"], e["label"]), []).append(e)
    kappas = sorted({e["kappa"] for e in entries})
    ks = ", ".join(f"{k:g}" for k in kappas)
    lines = [
        f"| flight | variant | runs ok (κ = {ks}) | "
        + " | ".join(f"median J/J_ref, κ = {k:g}" for k in kappas)
        + f" | true fails, believed holds (κ = {ks}) | true unstable | worst true margin (1/s) |",
        "|---|---|---|" + "---|" * len(kappas) + "---|---|---|",
    ]
    for (flight, label), es in groups.items():
        by_k = {e["kappa"]: e for e in es}
        cells = [by_k.get(k) for k in kappas]
        ok = " / ".join(f"{c['ok']}" if c else "—" for c in cells)
        ratios = " | ".join(f"{c['median_J_ratio']:.3f}" if c else "—" for c in cells)
        fails = " / ".join(share(c) if c else "—" for c in cells)
        unstable = sum(c["true_unstable"] for c in cells if c)
        worst = min(c["worst_true_margin"] for c in cells if c)
        lines.append(f"| {flight} | {label} | {ok} | {ratios} | {fails} | {unstable} | {worst:.3g} |")
    return "\n".join(lines)


def last_frozen_margins(path):
    """(believed, true) certificate margin of the last frozen time's first loop."""
    last = None
    with open(path, newline="") as f:
        for row in csv.DictReader(f):
            last = row
    if last is None:
        return math.nan, math.nan
    return number(last, "certificate_margin"), number(last, "true_certificate_margin")


def scenario_table(folder):
    names = sorted(d for d in os.listdir(folder)
                   if os.path.isfile(os.path.join(folder, d, "summary.json")))
    summaries = OrderedDict()
    for n in names:
        with open(os.path.join(folder, n, "summary.json")) as f:
            summaries[n] = json.load(f)
    # Keep the file's order: the reference first within each flight, then the others by name
    # as written (simulate writes folders, not an order; sort so the output is deterministic).
    flights = OrderedDict()
    for n in names:
        flight, label = split_variant(n)
        flights.setdefault(flight, []).append(label)
    lines = [
        "| flight | design model | status | J | J/J_ref | max \\|h − h_ref\\| (m) | "
        "final h − h_ref (m) | final u − u_ref (m/s) | min margin believed / true (1/s) | "
        "margin at the last redesign believed / true (1/s) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for flight, labels in flights.items():
        ref = next((l for l in REFERENCE_LABELS if l in labels), labels[0])
        labels = [ref] + [l for l in labels if l != ref]
        j_ref = summaries[f"{flight}.{ref}" if flight else ref]["cost_J"]
        for label in labels:
            name = f"{flight}.{label}" if flight else label
            s = summaries[name]
            frozen = os.path.join(folder, name, "frozen.csv")
            end_b, end_t = last_frozen_margins(frozen) if os.path.isfile(frozen) else (
                math.nan, math.nan)
            lines.append(
                f"| {flight} | {label} | {s['status']} | {s['cost_J']:.6g} | "
                f"{s['cost_J'] / j_ref:.3f} | {s['max_abs_h_err_m']:.3f} | "
                f"{s['final_h_err_m']:.3f} | {s['final_u_err_mps']:.4f} | "
                f"{s['min_certificate_margin']:.3g} / {s['min_true_certificate_margin']:.3g} | "
                f"{end_b:.3g} / {end_t:.3g} |")
    return "\n".join(lines)


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("results", help="a campaign store (runs.csv) or a `simulate` output folder")
    p.add_argument("--long", action="store_true", help="one row per flight, variant and κ")
    p.add_argument("--csv", help="also write the campaign table (long form) as CSV here")
    a = p.parse_args()
    runs = os.path.join(a.results, "runs.csv")
    if not os.path.isfile(runs):
        print(scenario_table(a.results))
        return
    entries = table(read_runs(runs))
    if not entries:
        sys.exit(f"{runs}: no runs")
    print(markdown_long(entries) if a.long else markdown_wide(entries))
    if a.csv:
        with open(a.csv, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(entries[0].keys()), lineterminator="\n")
            w.writeheader()
            w.writerows(entries)


if __name__ == "__main__":
    main()
