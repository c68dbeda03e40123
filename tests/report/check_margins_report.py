#!/usr/bin/env python3
"""The report's "Robustness margins" section (docs/report.md) against an independent
computation from the store: frozen.bin decoded here (docs/results-format.md, "Frozen record";
the decoder of tools/output_digests.py), runs.csv and frozen.idx read with the csv module, the
statistics in numpy. Checks margins.csv cell by cell and the displayed table of report.md.

    check_margins_report.py RESULTS_DIR REPORT_DIR
"""
import csv
import math
import os
import struct
import sys

import numpy as np

# Order of the margins section (docs/margins.md, VisitRecordedMargins).
NAMES = ["gm_low_db_e", "gm_high_db_e", "pm_deg_e", "wc_e", "delay_margin_s_e",
         "gm_low_db_t", "gm_high_db_t", "pm_deg_t", "wc_t", "delay_margin_s_t",
         "disk_alpha_e", "disk_alpha_t", "disk_alpha", "disk_gm_db", "disk_pm_deg"]
PAPER = (6.0, 60.0)  # dB, deg: the paper's claim
MIL = (6.0, 45.0)    # MIL-F-9490D
HOLD_DELAY_S = 0.05  # half the 0.1 s step
# The CSV holds shortest round-trip doubles of the same IEEE values: equal up to rounding of
# the min/max (none) — only the shares are quotients, and those are computed the same way.
REL_TOL = 1e-12


def decode(blob):
    """[(t, status, {name: value})] of one run's frozen records, one per frozen time."""
    out, p = [], 0
    while p + 48 <= len(blob):
        t, _loop, _st, _path, n_plant, n_closed, n_true, flags, mstatus = struct.unpack_from(
            "<dBBBBBBBB", blob, p)
        p += 48 + 8 * (n_plant + n_closed)
        if flags & 1:
            p += 16 + 8 * n_true
        values = None
        if flags & 2:
            values = dict(zip(NAMES, struct.unpack_from("<15d", blob, p)))
            p += 8 * 15
        if out and out[-1][0] == t:  # a later loop of the same time repeats its margins
            continue
        out.append((t, mstatus if flags & 2 else 0, values))
    return out


def read_csv(path):
    with open(path, newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


def expected_groups(results):
    runs = [r for r in read_csv(os.path.join(results, "runs.csv")) if r["controller"] == "ars_lqr"]
    index = {int(r["run_id"]): (int(r["offset"]), int(r["bytes"]))
             for r in read_csv(os.path.join(results, "frozen.idx"))}
    with open(os.path.join(results, "frozen.bin"), "rb") as f:
        frozen = f.read()
    groups = {}
    for r in runs:
        key = (r["variant"], float(r["kappa"]), int(r["steps"]))
        g = groups.setdefault(key, {"rows": [], "failed": 0})
        rid = int(r["run_id"])
        if rid not in index:
            continue
        off, n = index[rid]
        for t, status, v in decode(frozen[off:off + n]):
            if status == 1:
                g["rows"].append((rid, t, v))
            elif status != 0:
                g["failed"] += 1
    out = {}
    for key, g in groups.items():
        rows = g["rows"]
        col = {n: np.array([v[n] for _, _, v in rows], dtype=float) for n in NAMES}

        def nanmin(a):
            a = a[~np.isnan(a)]
            return float(a.min()) if a.size else math.nan

        def nanmax(a):
            a = a[~np.isnan(a)]
            return float(a.max()) if a.size else math.nan

        def meets(gm, pm):
            with np.errstate(invalid="ignore"):
                ok = ((col["gm_low_db_e"] <= -gm) & (col["gm_high_db_e"] >= gm) &
                      (col["gm_low_db_t"] <= -gm) & (col["gm_high_db_t"] >= gm) &
                      (col["pm_deg_e"] >= pm) & (col["pm_deg_t"] >= pm))
            return int(ok.sum())

        n = len(rows)
        e = {"designs": n, "designs_failed": g["failed"],
             "min_pm_deg_e": nanmin(col["pm_deg_e"]), "min_pm_deg_t": nanmin(col["pm_deg_t"]),
             "min_delay_margin_s_e": nanmin(col["delay_margin_s_e"]),
             "min_delay_margin_s_t": nanmin(col["delay_margin_s_t"]),
             "max_gm_low_db": nanmax(np.concatenate([col["gm_low_db_e"], col["gm_low_db_t"]]))}
        alpha = col["disk_alpha"]
        if n and not np.all(np.isnan(alpha)):
            i = int(np.nanargmin(alpha))  # the first of the least
            e.update(min_disk_alpha=float(alpha[i]), min_disk_alpha_gm_db=col["disk_gm_db"][i],
                     min_disk_alpha_pm_deg=col["disk_pm_deg"][i])
        else:
            e.update(min_disk_alpha=math.nan, min_disk_alpha_gm_db=math.nan,
                     min_disk_alpha_pm_deg=math.nan)
        e["meets_6db_60deg"] = meets(*PAPER)
        e["meets_6db_45deg"] = meets(*MIL)
        with np.errstate(invalid="ignore"):
            dm = np.minimum(col["delay_margin_s_e"], col["delay_margin_s_t"])  # NaN if either
            e["delay_above_hold"] = int((dm > HOLD_DELAY_S).sum())
        for k in ("6db_60deg", "6db_45deg"):
            e["share_" + k] = e["meets_" + k] / n if n else None
        e["share_delay_above_hold"] = e["delay_above_hold"] / n if n else None
        pm = np.minimum(col["pm_deg_e"], col["pm_deg_t"])
        if n and not np.all(np.isnan(pm)):
            i = int(np.nanargmin(pm))
            e.update(worst_run_id=rows[i][0], worst_t_s=rows[i][1], worst_pm_deg=float(pm[i]),
                     worst_delay_margin_s=float(dm[i]))
        else:
            e.update(worst_run_id=None, worst_t_s=None, worst_pm_deg=math.nan,
                     worst_delay_margin_s=math.nan)
        out[key] = e
    return out


def same(csv_text, value):
    if value is None:
        return csv_text == ""
    if isinstance(value, int):
        return csv_text == str(value)
    got = float(csv_text)
    if math.isnan(value) or math.isnan(got):
        return math.isnan(value) and math.isnan(got)
    if math.isinf(value) or math.isinf(got):
        return got == value
    return math.isclose(got, value, rel_tol=REL_TOL, abs_tol=0.0)


def main():
    results, report = sys.argv[1:]
    expected = expected_groups(results)
    rows = read_csv(os.path.join(report, "margins.csv"))
    problems = []
    keys = [(r["variant"], float(r["kappa"]), int(r["steps"])) for r in rows]
    if keys != sorted(expected):
        problems.append(f"groups {keys} != expected {sorted(expected)}")
    for r, key in zip(rows, keys):
        e = expected.get(key)
        if e is None:
            continue
        for name, value in e.items():
            if not same(r[name], value):
                problems.append(f"{key} {name}: margins.csv {r[name]!r}, expected {value!r}")
    # A second source: the run-level worst margins of runs.csv (docs/margins.md) fold into the
    # group's (min over channels and runs; the lower gain margin max).
    runs = [r for r in read_csv(os.path.join(results, "runs.csv")) if r["controller"] == "ars_lqr"]
    for key, e in expected.items():
        mine = [r for r in runs if (r["variant"], float(r["kappa"]), int(r["steps"])) == key]
        for run_col, value, fold in (
                ("min_pm_deg", min(e["min_pm_deg_e"], e["min_pm_deg_t"]), min),
                ("min_delay_margin_s", min(e["min_delay_margin_s_e"], e["min_delay_margin_s_t"]), min),
                ("min_disk_alpha", e["min_disk_alpha"], min),
                ("max_gm_low_db", e["max_gm_low_db"], max)):
            folded = fold(float(r[run_col]) for r in mine)
            if not math.isclose(folded, value, rel_tol=REL_TOL):
                problems.append(f"{key} {run_col}: runs.csv folds to {folded!r}, frozen.bin {value!r}")
    md = open(os.path.join(report, "report.md"), encoding="utf-8").read()
    if "\n## Robustness margins\n" not in md:
        problems.append("report.md has no 'Robustness margins' section")
    else:
        section = md.split("\n## Robustness margins\n", 1)[1].split("\n## ", 1)[0]
        lines = [ln for ln in section.splitlines() if ln.startswith("| ")]
        body = lines[1:]  # the header, then the rows (the separator starts "|-")
        if len(body) != len(rows):
            problems.append(f"report.md's margins table has {len(body)} rows, margins.csv {len(rows)}")
        for ln, key in zip(body, keys):
            e = expected[key]
            cells = [c.strip() for c in ln.strip("|").split("|")]
            share = f"{100 * e['share_6db_60deg']:.3g}%" if e["designs"] else "—"
            if cells[3] != str(e["designs"]) or cells[12] != share:
                problems.append(f"report.md row {cells} for {key}: expected designs "
                                f"{e['designs']} and paper share {share}")
    if problems:
        sys.exit("FAIL:\n  " + "\n  ".join(problems))
    for key in sorted(expected):
        e = expected[key]
        print(f"{key}: {e['designs']} designs, min PM {e['min_pm_deg_e']:.4g}/"
              f"{e['min_pm_deg_t']:.4g} deg, min delay margin {e['min_delay_margin_s_e']:.4g}/"
              f"{e['min_delay_margin_s_t']:.4g} s, 6 dB/60 deg {e['meets_6db_60deg']}, "
              f"6 dB/45 deg {e['meets_6db_45deg']}, delay > 0.05 s {e['delay_above_hold']}")
    print(f"margins.csv and report.md agree with frozen.bin: {len(rows)} groups")


if __name__ == "__main__":
    main()
