#!/usr/bin/python3
# SPDX-License-Identifier: GPL-3.0-or-later
"""Check the store's window series and the report's envelope of ln σ_max(Φ(t + W, t)) over
window start time (docs/results-format.md "Window series", docs/report.md "Window growth over
time") against an independent reading of the store: ltv_windows.bin and ltv_windows.idx decoded
here with struct (nothing of icestab's code), runs.csv with the csv module, manifest.json with
json, quantiles by nearest rank in numpy.

    /usr/bin/python3 tests/report/check_ltv_window_envelope.py RESULTS_DIR REPORT_DIR

Checks:
  1. The store: manifest.json "ltv_windows" = "icestab-ltv-windows-1"; ltv_windows.idx in run id
     order, contiguous from offset 0, adding up to ltv_windows.bin's size; each series "ISLW",
     its count, 8 + 16·count bytes; a series for exactly the runs whose ltv_certified is set.
  2. Each series against runs.csv and the manifest: starts 0, stride, …, each window inside the
     run (t + W ≤ t_end), an ok run's last window the last that fits; the largest ln σ_max is
     ln(ltv_max_window_growth) and its (first) start ltv_max_window_t_s (a run with no window:
     ltv_max_window_t_s = 0).
  3. ltv_window_envelope.csv: per group (variant, κ, N) and start time (to the microsecond) the
     runs with a window there, those with ln σ_max > 0, and min, 5th percentile, median, 95th
     percentile, max (nearest rank) — every row, in order.
  4. report.md's "Window growth over time": one row per group with the runs, the largest max
     (= ln of ltv_groups.csv's worst_window_growth) and the windows growing; the 0-line sentence.
Exit 0 when everything agrees, 1 with every disagreement listed.
"""

import collections
import csv
import json
import math
import os
import struct
import sys

import numpy as np

MAGIC = b"ISLW"
FORMAT = "icestab-ltv-windows-1"
HEADING = "## Window growth over time"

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


def nearest_rank(values, q):
    v = np.sort(np.asarray(values, dtype=float))
    n = len(v)
    if q <= 0:
        return float(v[0])
    if q >= 1:
        return float(v[-1])
    k = max(1, math.ceil(q * n))
    return float(v[min(k, n) - 1])


def read_series(results):
    """{run_id: [(t_s, log_growth)]} from ltv_windows.idx and ltv_windows.bin, checked."""
    index = read_csv(os.path.join(results, "ltv_windows.idx"))
    with open(os.path.join(results, "ltv_windows.bin"), "rb") as f:
        data = f.read()
    out = {}
    offset, previous = 0, -1
    for r in index:
        rid, off, n = int(r["run_id"]), int(r["offset"]), int(r["bytes"])
        if rid <= previous:
            fail(f"ltv_windows.idx: run {rid} after run {previous}")
        if off != offset:
            fail(f"ltv_windows.idx: run {rid} at offset {off}, expected {offset}")
        blob = data[off:off + n]
        if len(blob) != n or n < 8 or blob[:4] != MAGIC:
            fail(f"ltv_windows.bin: run {rid}'s {n} bytes at {off} are not a series")
            break
        (count,) = struct.unpack_from("<I", blob, 4)
        if n != 8 + 16 * count:
            fail(f"ltv_windows.bin: run {rid}: {count} windows in {n} bytes")
            break
        out[rid] = [struct.unpack_from("<dd", blob, 8 + 16 * i) for i in range(count)]
        offset, previous = off + n, rid
    if offset != len(data):
        fail(f"ltv_windows.bin: {len(data)} bytes, the index covers {offset}")
    return out


def main():
    results, report = sys.argv[1:3]
    manifest = json.load(open(os.path.join(results, "manifest.json"), encoding="utf-8"))
    if manifest.get("ltv_windows") != FORMAT:
        fail(f"manifest.json: ltv_windows = {manifest.get('ltv_windows')!r}, expected {FORMAT}")
    settings = {}
    for v in manifest["variants"]:
        a = v["analysis"]
        settings[v["name"]] = (a["ltv_window_s"], a["ltv_window_stride_s"], v["t_end_s"], v["dt_s"])
    series = read_series(results)
    runs = read_csv(os.path.join(results, "runs.csv"))
    runs.sort(key=lambda r: int(r["run_id"]))

    # 1-2. The series against runs.csv and the manifest.
    analysed = [r for r in runs if r["ltv_certified"] != ""]
    if sorted(series) != [int(r["run_id"]) for r in analysed]:
        fail(f"ltv_windows.idx: series of runs {sorted(series)}, runs.csv's analysed runs "
             f"{[int(r['run_id']) for r in analysed]}")
    windows_total = 0
    for r in analysed:
        rid = int(r["run_id"])
        s = series.get(rid)
        if s is None:
            continue
        W, stride, t_end, dt = settings[r["variant"]]
        step_w, step_s = round(W / dt), round(stride / dt)
        windows_total += len(s)
        for j, (t, g) in enumerate(s):
            # The analysis starts a window every stride on the step grid: t_j = j·stride_steps·dt.
            if t != j * step_s * dt:
                fail(f"run {rid} window {j}: start {t!r}, expected {j * step_s * dt!r}")
            if not math.isfinite(g):
                fail(f"run {rid} window {j}: ln sigma_max = {g}")
        if s:
            last_start_step = round(s[-1][0] / dt)
            if last_start_step + step_w > round(t_end / dt):
                fail(f"run {rid}: its last window ({s[-1][0]} s + {W} s) ends after t_end {t_end}")
            if r["status"] == "ok" and last_start_step + step_s + step_w <= round(t_end / dt):
                fail(f"run {rid} (ok): its series stops at {s[-1][0]} s, another window fits")
            g = np.array([x[1] for x in s])
            j = int(np.argmax(g))  # the first largest
            want = num(r["ltv_max_window_growth"])
            if not math.isclose(math.exp(g[j]), want, rel_tol=4e-16, abs_tol=0.0):
                fail(f"run {rid}: exp(max ln sigma_max) = {math.exp(g[j])!r}, runs.csv "
                     f"ltv_max_window_growth {want!r}")
            if s[j][0] != num(r["ltv_max_window_t_s"]):
                fail(f"run {rid}: the largest window starts at {s[j][0]!r}, runs.csv "
                     f"ltv_max_window_t_s {r['ltv_max_window_t_s']}")
        else:
            if num(r["ltv_max_window_t_s"]) != 0.0:
                fail(f"run {rid}: no window, but ltv_max_window_t_s = {r['ltv_max_window_t_s']}")
            if r["status"] == "ok" and round(W / dt) <= round(t_end / dt):
                fail(f"run {rid} (ok): no window although one fits in t_end = {t_end}")
    print(f"ltv_windows.bin: {len(series)} series, {windows_total} windows, each checked against "
          "runs.csv (the worst window is ltv_max_window_growth at ltv_max_window_t_s)")

    # 3. The envelope.
    groups = collections.defaultdict(lambda: collections.defaultdict(list))
    group_runs = collections.Counter()
    no_window = collections.Counter()
    for r in analysed:
        rid = int(r["run_id"])
        if rid not in series:
            continue
        k = (r["variant"], float(r["kappa"]), int(r["steps"]))
        group_runs[k] += 1
        no_window[k] += not series[rid]
        for t, g in series[rid]:
            groups[k][round(t * 1e6)].append(g)
    expected = []
    for k in sorted(groups.keys() | group_runs.keys()):
        for t_us in sorted(groups[k]):
            v = groups[k][t_us]
            expected.append((k, t_us * 1e-6, len(v), sum(x > 0 for x in v),
                             [min(v), nearest_rank(v, 0.05), nearest_rank(v, 0.5),
                              nearest_rank(v, 0.95), max(v)]))
    rows = read_csv(os.path.join(report, "ltv_window_envelope.csv"))
    if len(rows) != len(expected):
        fail(f"ltv_window_envelope.csv: {len(rows)} rows, expected {len(expected)}")
    stats = ["log_growth_" + s for s in ("min", "p05", "median", "p95", "max")]
    for got, (k, t, n, growing, spread) in zip(rows, expected):
        gk = (got["variant"], float(got["kappa"]), int(got["steps"]))
        if gk != k or float(got["t_s"]) != t:
            fail(f"ltv_window_envelope.csv: row {gk} @ {got['t_s']}, expected {k} @ {t!r}")
            break
        if int(got["runs"]) != n or int(got["growing"]) != growing or got["exact"] != "1":
            fail(f"ltv_window_envelope.csv {k} @ {t}: runs {got['runs']} growing {got['growing']} "
                 f"exact {got['exact']}, expected {n}, {growing}, 1")
        for name, want in zip(stats, spread):
            if not same(num(got[name]), want):
                fail(f"ltv_window_envelope.csv {k} @ {t} {name}: {got[name]}, expected {want!r}")
    print(f"ltv_window_envelope.csv: {len(rows)} rows over {len(group_runs)} groups, as recomputed")

    # 4. report.md's summary and the worst window of ltv_groups.csv.
    md = open(os.path.join(report, "report.md"), encoding="utf-8").read()
    if HEADING not in md:
        fail(f"report.md has no '{HEADING}' section")
    else:
        body = md.split(HEADING, 1)[1].split("\n## ", 1)[0]
        if "The 0 line divides growth from decay" not in body:
            fail("report.md: the envelope section does not say what the 0 line means")
        table = [line for line in body.splitlines() if line.startswith("|")][2:]
        cells = [[c.strip() for c in line.strip("|").split(" |")] for line in table]
        worst = {(g["variant"], float(g["kappa"]), int(g["steps"])): num(g["worst_window_growth"])
                 for g in read_csv(os.path.join(report, "ltv_groups.csv"))}
        keys = sorted(group_runs)
        if len(cells) != len(keys):
            fail(f"report.md: {len(cells)} envelope rows, expected {len(keys)} groups")
        for c, k in zip(cells, keys):
            if c[3] != f"{group_runs[k]} ({no_window[k]})":
                fail(f"report.md {k}: runs {c[3]}, expected {group_runs[k]} ({no_window[k]})")
            maxima = [(max(v), t_us) for t_us, v in sorted(groups[k].items())]
            if maxima:
                m = max(x for x, _ in maxima)
                t_us = next(t for x, t in maxima if x == m)
                want = f"{m:.4g} ({t_us * 1e-6:.5g})"
                if c[8] != want:
                    fail(f"report.md {k}: largest max {c[8]}, expected {want}")
                if not math.isclose(math.exp(m), worst[k], rel_tol=4e-16, abs_tol=0.0):
                    fail(f"{k}: the envelope's largest max exp({m!r}) is not ltv_groups.csv's "
                         f"worst_window_growth {worst[k]!r}")
                total = sum(len(v) for v in groups[k].values())
                grow = sum(x > 0 for v in groups[k].values() for x in v)
                want = f"{grow}/{total} ({100 * grow / total:.3g} %)"
                if c[10] != want:
                    fail(f"report.md {k}: windows growing {c[10]}, expected {want}")
        print(f"report.md: the envelope section, {len(cells)} groups as recomputed")

    if problems:
        print(f"FAIL: {len(problems)} disagreements", file=sys.stderr)
        for p in problems[:50]:
            print("  " + p, file=sys.stderr)
        return 1
    print("OK: the window series and their envelope agree")
    return 0


if __name__ == "__main__":
    sys.exit(main())
