#!/usr/bin/env python3
"""The report's margin envelopes, worst designs with their frequency response, the step
table's margins and the controller comparison's margins (docs/report.md, "Robustness
margins") against independent computations: frozen.bin decoded here (check_margins_report.py's
decoder), runs.csv with the csv module, the quantiles, frequency responses and margins in numpy.

    check_margin_envelopes_report.py RESULTS_DIR REPORT_DIR

Checks:
  1. margin_envelopes.csv: every (group, frozen time) cell's five-number spreads (nearest rank)
     of pm_deg_e/t, delay_margin_s_e/t and disk_alpha, its designs and failures, from frozen.bin.
  2. step_table.csv: worst_pm_deg, worst_delay_margin_s, worst_disk_alpha per (variant, κ, N)
     from frozen.bin (the least over the group's designs and both channels).
  3. worst_designs.csv: each group's worst design (least PM over both channels, from
     frozen.bin), its stored margins, and, drawn, the exclusion disks of its disk margins.
  4. worst_design_response.csv: L_e(jω), L_t(jω) recomputed from worst_design_loops.csv
     (L = C (jωI − A)⁻¹ B + D, the other channel closed); the margins of that realization by a
     dense frequency grid with bisection (gain crossovers, PM, ωc, delay margin, per-channel
     disk α) against the stored ones of frozen.bin — the realization is the loop whose margins
     the flight recorded; the response touches each channel's exclusion disk.
  5. With several controllers: comparison.csv's margin rows (nearest-rank p05, median, p95 of
     runs.csv's min_pm_deg, min_delay_margin_s, min_disk_alpha over the ok runs) and report.md's
     comparison tables showing the reference's median.
"""
import csv
import math
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from check_margins_report import NAMES, decode, expected_groups, read_csv  # noqa: E402

REL_TOL = 1e-12      # exact doubles written in shortest round-trip form
RESPONSE_TOL = 1e-9  # numpy's LU against Eigen's on the same 7-state realization
# Margins of the realization by a grid and bisection against the flight's exact crossings
# (Hamiltonian eigenvalues refined by Newton): bisection to 1e-14 in ln ω leaves ~1e-12; the
# realization differs from the flight's (docs/margins.md: to 1e-5 relative in the sim tests).
MARGIN_TOL = 1e-5
DISK_TOL = 1e-5      # per-channel disk α: grid + golden-section refinement of the peak
QUANTITIES = ["pm_deg_e", "pm_deg_t", "delay_margin_s_e", "delay_margin_s_t", "disk_alpha"]
STATS = ["min", "p05", "median", "p95", "max"]


def same(text, value, rel=REL_TOL):
    got = float(text) if text not in ("",) else math.nan
    if math.isnan(value) or math.isnan(got):
        return math.isnan(value) and math.isnan(got)
    if math.isinf(value) or math.isinf(got):
        return got == value
    return math.isclose(got, value, rel_tol=rel, abs_tol=0.0)


def nearest_rank(sorted_values, q):
    n = len(sorted_values)
    if n == 0:
        return math.nan
    if q <= 0:
        return sorted_values[0]
    if q >= 1:
        return sorted_values[-1]
    k = max(1, math.ceil(q * n))
    return sorted_values[min(k, n) - 1]


def designs_by_run(results):
    """{run_id: [(t, status, values)]} for the ARS-LQR runs, and those runs' rows."""
    runs = [r for r in read_csv(os.path.join(results, "runs.csv")) if r["controller"] == "ars_lqr"]
    index = {int(r["run_id"]): (int(r["offset"]), int(r["bytes"]))
             for r in read_csv(os.path.join(results, "frozen.idx"))}
    with open(os.path.join(results, "frozen.bin"), "rb") as f:
        frozen = f.read()
    out = {}
    for r in runs:
        rid = int(r["run_id"])
        if rid in index:
            off, n = index[rid]
            out[rid] = decode(frozen[off:off + n])
    return out, runs


def key_of(r):
    return (r["variant"], float(r["kappa"]), int(r["steps"]))


def check_envelopes(results, report, problems):
    designs, runs = designs_by_run(results)
    cells = {}
    for r in runs:
        rid = int(r["run_id"])
        for t, status, v in designs.get(rid, []):
            if status == 0:
                continue
            c = cells.setdefault((key_of(r), round(t * 1e6)), {"designs": 0, "failed": 0,
                                                              **{q: [] for q in QUANTITIES}})
            if status != 1:
                c["failed"] += 1
                continue
            c["designs"] += 1
            for q in QUANTITIES:
                if not math.isnan(v[q]):
                    c[q].append(v[q])
    rows = read_csv(os.path.join(report, "margin_envelopes.csv"))
    got = {(key_of(r), round(float(r["t"]) * 1e6)): r for r in rows}
    if sorted(got) != sorted(cells):
        problems.append(f"margin_envelopes.csv has {len(got)} cells, frozen.bin {len(cells)}")
    for k, c in cells.items():
        r = got.get(k)
        if r is None:
            continue
        for name in ("designs", "failed"):
            if int(r[name]) != c[name]:
                problems.append(f"{k} {name}: {r[name]} != {c[name]}")
        for q in QUANTITIES:
            vals = sorted(c[q])
            for stat, p in zip(STATS, (0.0, 0.05, 0.5, 0.95, 1.0)):
                e = nearest_rank(vals, p)
                if not same(r[f"{q}_{stat}"], e):
                    problems.append(f"{k} {q}_{stat}: {r[q + '_' + stat]} != {e!r}")
    print(f"margin_envelopes.csv: {len(cells)} (group, time) cells agree with frozen.bin")
    return designs, runs


def check_step_table(designs, runs, report, problems):
    expected = {}
    for r in runs:
        e = expected.setdefault(key_of(r), {"pm": [], "delay": [], "alpha": []})
        for _t, status, v in designs.get(int(r["run_id"]), []):
            if status != 1:
                continue
            e["pm"] += [v["pm_deg_e"], v["pm_deg_t"]]
            e["delay"] += [v["delay_margin_s_e"], v["delay_margin_s_t"]]
            e["alpha"].append(v["disk_alpha"])
    rows = read_csv(os.path.join(report, "step_table.csv"))
    for r in rows:
        e = expected[key_of(r)]
        for col, vals in (("worst_pm_deg", e["pm"]), ("worst_delay_margin_s", e["delay"]),
                          ("worst_disk_alpha", e["alpha"])):
            vals = [x for x in vals if not math.isnan(x)]
            want = min(vals) if vals else math.nan
            if col not in r:
                problems.append(f"step_table.csv has no {col}")
            elif not same(r[col], want):
                problems.append(f"step_table.csv {key_of(r)} {col}: {r[col]} != {want!r}")
    md = open(os.path.join(report, "report.md"), encoding="utf-8").read()
    if "| worst PM (°) | worst delay margin (s) | worst disk α |" not in md:
        problems.append("report.md's step table has no margins columns")
    print(f"step_table.csv: worst PM, delay margin and disk α of {len(rows)} rows agree "
          "with frozen.bin")


def channel_loops(A, B, C, D, w):
    """L_e(jω), L_t(jω) (the other channel closed) at the frequencies w."""
    n = A.shape[0]
    M = 1j * w[:, None, None] * np.eye(n)[None] - A[None]
    X = np.linalg.solve(M, np.broadcast_to(B.astype(complex), (len(w),) + B.shape))
    L = C[None] @ X + D[None]
    le = L[:, 0, 0] - L[:, 0, 1] * L[:, 1, 0] / (1 + L[:, 1, 1])
    lt = L[:, 1, 1] - L[:, 1, 0] * L[:, 0, 1] / (1 + L[:, 0, 0])
    return le, lt


def refine(f, lo, hi, iters=200):
    """Bisection in ln ω of a sign change of f between lo and hi."""
    flo = f(lo)
    for _ in range(iters):
        mid = math.sqrt(lo * hi)
        fm = f(mid)
        if (fm > 0) == (flo > 0):
            lo, flo = mid, fm
        else:
            hi = mid
        if hi / lo - 1 < 1e-14:
            break
    return math.sqrt(lo * hi)


def grid_margins(loop, ch):
    """PM (deg), ωc, delay margin and disk α of one channel loop by a grid and bisection."""
    w = np.logspace(-6, 5, 88001)
    l = loop(w)[ch]
    g = np.log(np.abs(l))
    pms, wcs, delays = [], [], []
    for i in np.nonzero(np.sign(g[:-1]) != np.sign(g[1:]))[0]:
        wc = refine(lambda x: math.log(abs(loop(np.array([x]))[ch][0])), w[i], w[i + 1])
        lc = loop(np.array([wc]))[ch][0]
        pm = math.atan2(lc.imag, lc.real) + math.pi   # (0, 2π]
        pm = pm - 2 * math.pi if pm > math.pi else pm  # (−π, π]
        pms.append(math.degrees(pm))
        wcs.append(wc)
        delays.append((pm % (2 * math.pi)) / wc)
    disk = np.abs(1 / (1 + l) - 0.5)
    i = int(np.argmax(disk))
    lo, hi = w[max(i - 1, 0)], w[min(i + 1, len(w) - 1)]
    phi = (math.sqrt(5) - 1) / 2
    peak = lambda x: abs(1 / (1 + loop(np.array([x]))[ch][0]) - 0.5)  # noqa: E731
    a, b = math.log(lo), math.log(hi)
    for _ in range(200):
        c, d = b - phi * (b - a), a + phi * (b - a)
        if peak(math.exp(c)) > peak(math.exp(d)):
            b = d
        else:
            a = c
        if b - a < 1e-13:
            break
    alpha = 1 / max(peak(math.exp((a + b) / 2)), float(disk[i]))
    if not pms:
        return math.inf, math.nan, math.inf, alpha
    k = int(np.argmin(np.abs(pms)))
    return pms[k], wcs[k], min(delays), alpha


def check_worst_designs(results, report, designs, problems):
    groups = expected_groups(results)
    rows = read_csv(os.path.join(report, "worst_designs.csv"))
    want = {k: g for k, g in groups.items() if g["worst_run_id"] is not None}
    if sorted(key_of(r) for r in rows) != sorted(want):
        problems.append(f"worst_designs.csv groups {[key_of(r) for r in rows]} != {sorted(want)}")
    loops = {}
    for r in read_csv(os.path.join(report, "worst_design_loops.csv")):
        m = loops.setdefault(key_of(r), {})
        m.setdefault(r["matrix"], {})[(int(r["row"]), int(r["col"]))] = float(r["value"])
    response = {}
    for r in read_csv(os.path.join(report, "worst_design_response.csv")):
        response.setdefault((key_of(r), r["channel"]), []).append(
            (float(r["w_rad_s"]), complex(float(r["re"]), float(r["im"])),
             float(r["mag_db"]), float(r["phase_deg"])))
    drawn = 0
    for r in rows:
        k = key_of(r)
        g = want.get(k)
        if g is None:
            continue
        if int(r["run_id"]) != g["worst_run_id"] or not same(r["t_s"], g["worst_t_s"]):
            problems.append(f"{k}: worst design {r['run_id']} @ {r['t_s']}, frozen.bin "
                            f"{g['worst_run_id']} @ {g['worst_t_s']}")
            continue
        stored = next(v for t, s, v in designs[g["worst_run_id"]] if t == g["worst_t_s"])
        for name in NAMES:
            if not same(r[name], stored[name]):
                problems.append(f"{k} {name}: worst_designs.csv {r[name]}, frozen.bin {stored[name]!r}")
        if r["drawn"] != "1":
            problems.append(f"{k}: not drawn ({r['reason']})")
            continue
        drawn += 1
        mats = {}
        for name in "ABCD":
            cells = loops[k][name]
            shape = (max(i for i, _ in cells) + 1, max(j for _, j in cells) + 1)
            mats[name] = np.zeros(shape)
            for (i, j), v in cells.items():
                mats[name][i, j] = v
        A, B, C, D = mats["A"], mats["B"], mats["C"], mats["D"]
        loop = lambda w: channel_loops(A, B, C, D, w)  # noqa: E731
        for ch, label in ((0, "e"), (1, "t")):
            pts = response[(k, label)]
            w = np.array([p[0] for p in pts])
            l = loop(w)[ch]
            got = np.array([p[1] for p in pts])
            err = np.max(np.abs(got - l) / np.maximum(np.abs(l), 1e-300))
            if err > RESPONSE_TOL:
                problems.append(f"{k} channel {label}: response differs from the realization by {err:.3g}")
            mag_err = max(abs(p[2] - 20 * math.log10(abs(p[1]))) for p in pts)
            ph_err = max(abs(p[3] - math.degrees(math.atan2(p[1].imag, p[1].real))) for p in pts)
            if mag_err > 1e-9 or ph_err > 1e-9:
                problems.append(f"{k} channel {label}: mag_db/phase_deg inconsistent with re, im")
            pm, wc, delay, alpha = grid_margins(loop, ch)
            for name, mine in ((f"pm_deg_{label}", pm), (f"wc_{label}", wc),
                               (f"delay_margin_s_{label}", delay), (f"disk_alpha_{label}", alpha)):
                tol = DISK_TOL if name.startswith("disk") else MARGIN_TOL
                if not same(repr(mine), stored[name], rel=tol):
                    problems.append(f"{k} {name}: the realization's {mine!r}, frozen.bin {stored[name]!r}")
            # The exclusion disk of the channel's disk margin: on the real axis from
            # −(2 + α)/(2 − α) to −(2 − α)/(2 + α); the response stays outside it and touches it.
            a = stored[f"disk_alpha_{label}"]
            if a < 2:
                left, right = -(2 + a) / (2 - a), -(2 - a) / (2 + a)
                centre, radius = (left + right) / 2, (right - left) / 2
                if not (same(r[f"disk_center_{label}"], centre, 1e-12) and
                        same(r[f"disk_radius_{label}"], radius, 1e-12)):
                    problems.append(f"{k}: disk region {label} {r['disk_center_' + label]}, "
                                    f"{r['disk_radius_' + label]} != {centre}, {radius}")
                gap = (np.abs(got - centre) - radius) / radius
                if gap.min() < -DISK_TOL or gap.min() > DISK_TOL:
                    problems.append(f"{k} channel {label}: the response's least distance to the "
                                    f"exclusion disk is {gap.min():.3g} of its radius (expected 0)")
        if stored["disk_alpha"] > min(stored["disk_alpha_e"], stored["disk_alpha_t"]) * (1 + 1e-9):
            problems.append(f"{k}: simultaneous disk α above a channel's")
        print(f"{k}: worst design run {r['run_id']} @ {float(r['t_s']):.5g} s drawn; PM "
              f"{stored['pm_deg_e']:.4g}/{stored['pm_deg_t']:.4g} deg, disk alpha "
              f"{stored['disk_alpha_e']:.4g}/{stored['disk_alpha_t']:.4g}; the realization "
              "reproduces them")
    print(f"worst_designs.csv: {len(rows)} groups, {drawn} drawn, agree with frozen.bin")


def check_comparison(results, report, problems):
    path = os.path.join(report, "comparison.csv")
    if not os.path.exists(path):
        return
    runs = read_csv(os.path.join(results, "runs.csv"))
    first_steps = {}
    for r in runs:
        first_steps.setdefault(r["variant"], r["steps"])
    rows = [r for r in read_csv(path)
            if r["metric"] in ("min_pm_deg", "min_delay_margin_s", "min_disk_alpha")]
    expected = {}
    for r in runs:
        if r["controller"] == "open_loop" or r["steps"] != first_steps[r["variant"]]:
            continue
        if r["status"] != "ok" or math.isnan(float(r["min_pm_deg"])):
            continue
        for k in (r["kappa"], "all"):
            for m in ("min_pm_deg", "min_delay_margin_s", "min_disk_alpha"):
                expected.setdefault((r["variant"], k, m), []).append(float(r[m]))
    kappas = {}
    for (v, k, _m) in expected:
        kappas.setdefault(v, set()).add(k)
    expected = {key: vals for key, vals in expected.items()
                if key[1] != "all" or len(kappas[key[0]]) > 2}  # "all" only with several κ
    got = {(r["variant"], r["kappa"] if r["kappa"] == "all" else repr(float(r["kappa"])),
            r["metric"]): r for r in rows}
    norm = {(v, k if k == "all" else repr(float(k)), m): vals for (v, k, m), vals in expected.items()}
    if sorted(got) != sorted(norm):
        problems.append(f"comparison.csv margin rows {sorted(got)} != {sorted(norm)}")
    for key, vals in norm.items():
        r = got.get(key)
        if r is None:
            continue
        vals = sorted(x for x in vals if not math.isnan(x))
        for col, q in (("p05", 0.05), ("median", 0.5), ("p95", 0.95)):
            if not same(r[col], nearest_rank(vals, q)):
                problems.append(f"comparison.csv {key} {col}: {r[col]} != {nearest_rank(vals, q)!r}")
    md = open(os.path.join(report, "report.md"), encoding="utf-8").read()
    section = md.split("\n## Controller comparison\n", 1)[1].split("\n## ", 1)[0]
    tables = 0
    for table in section.split("\n### ")[1:]:
        heading = table.splitlines()[0]  # "VARIANT vs REFERENCE, κ = K"
        pair, k = heading.rsplit(", κ = ", 1)
        reference = pair.split(" vs ", 1)[1]
        k = k if k == "all" else repr(float(k))
        for m in ("min_pm_deg", "min_delay_margin_s", "min_disk_alpha"):
            vals = norm.get((reference, k, m))
            if vals is None:
                continue
            tables += 1
            vals = sorted(vals)
            shown = (f"{nearest_rank(vals, 0.5):.4g} [{nearest_rank(vals, 0.05):.4g}, "
                     f"{nearest_rank(vals, 0.95):.4g}]")
            lines = [ln for ln in table.splitlines() if ln.startswith(f"| {m} |")]
            cells = [c.strip() for c in lines[0].strip("|").split("|")] if lines else []
            # The variant's margins where it has them (AN-NDI's sampled loop), else "—".
            vv = sorted(norm.get((pair.split(" vs ", 1)[0], k, m), []))
            variant = (f"{nearest_rank(vv, 0.5):.4g} [{nearest_rank(vv, 0.05):.4g}, "
                       f"{nearest_rank(vv, 0.95):.4g}]") if vv else "—"
            if len(cells) < 4 or cells[2] != shown or cells[3] != variant:
                problems.append(f"report.md, {heading}: {m} row {cells}, expected the "
                                f"reference's {shown} and {variant} for the variant")
    if norm and tables == 0:
        problems.append("report.md's comparison tables show no margins")
    print(f"comparison.csv: {len(norm)} margin rows agree with runs.csv; report.md shows them")


def main():
    results, report = sys.argv[1:]
    problems = []
    designs, runs = check_envelopes(results, report, problems)
    check_step_table(designs, runs, report, problems)
    check_worst_designs(results, report, designs, problems)
    check_comparison(results, report, problems)
    if problems:
        sys.exit("FAIL:\n  " + "\n  ".join(problems[:60]))
    print("margin envelopes, worst designs, step table and comparison margins agree")


if __name__ == "__main__":
    main()
