#!/usr/bin/python3
# SPDX-License-Identifier: GPL-3.0-or-later
"""Checks an `icestab export` HDF5 file against the store it came from, read here without
icestab's code (docs/results-format.md): /runs against runs.csv (Python's csv module), /frozen
against frozen.bin and frozen.idx (decoded here from the "Frozen record" layout with struct),
the root attributes against manifest.json (flattened here by the rules of "HDF5 export").
Numbers must be equal exactly (NaN where NaN); exits 1 naming every difference.

    /usr/bin/python3 tests/cli/check_hdf5_export.py RESULTS_DIR FILE.h5
"""
import csv
import json
import math
import os
import struct
import sys

import h5py
import numpy as np

MARGIN_NAMES = [
    "gm_low_db_e", "gm_high_db_e", "pm_deg_e", "wc_e", "delay_margin_s_e",
    "gm_low_db_t", "gm_high_db_t", "pm_deg_t", "wc_t", "delay_margin_s_t",
    "disk_alpha_e", "disk_alpha_t", "disk_alpha", "disk_gm_db", "disk_pm_deg",
]
TEXT_COLUMNS = {"variant", "status", "message", "controller", "ltv_certified", "optimal_status"}
INTEGER_COLUMNS = {"run_id", "ic_index", "steps", "saturated_steps", "n_redesigns",
                   "q_sign_changes"}
EXTRA_ATTRIBUTES = {"manifest_json", "export_format", "exported_by"}

problems = []


def same(a, b):
    """Exact equality of two numbers, NaN equal to NaN."""
    a, b = float(a), float(b)
    return (math.isnan(a) and math.isnan(b)) or a == b


def text(v):
    return v.decode("utf-8") if isinstance(v, bytes) else str(v)


def check_runs(results, runs):
    with open(os.path.join(results, "runs.csv"), newline="", encoding="utf-8") as f:
        reader = csv.reader(f)
        header = next(reader)
        rows = list(reader)
    if list(runs.dtype.names) != header:
        problems.append(f"/runs columns {runs.dtype.names} != runs.csv header {header}")
        return 0
    if len(runs) != len(rows):
        problems.append(f"/runs has {len(runs)} rows, runs.csv {len(rows)}")
        return 0
    for c, name in enumerate(header):
        kind = runs.dtype[name].kind
        want = "O" if name in TEXT_COLUMNS else "i" if name in INTEGER_COLUMNS else "f"
        if kind != want or (want == "f" and runs.dtype[name].itemsize != 8) or (
                want == "i" and runs.dtype[name].itemsize != 8):
            problems.append(f"/runs column {name}: dtype {runs.dtype[name]}, expected {want}8")
            continue
        for r, row in enumerate(rows):
            got, cell = runs[name][r], row[c]
            if want == "O":
                ok = text(got) == cell
            elif want == "i":
                ok = int(got) == int(cell)
            else:
                ok = same(got, float(cell))
            if not ok:
                problems.append(f"/runs row {r} column {name}: {got!r} != runs.csv {cell!r}")
    return len(rows)


def decode_frozen(results):
    """frozen.bin's records in run-id order as dicts, through frozen.idx."""
    with open(os.path.join(results, "frozen.idx"), newline="", encoding="utf-8") as f:
        index = sorted((int(r["run_id"]), int(r["offset"]), int(r["bytes"]))
                       for r in csv.DictReader(f))
    blob = open(os.path.join(results, "frozen.bin"), "rb").read()
    out = []
    for run_id, offset, size in index:
        p, end = offset, offset + size
        if end > len(blob):
            problems.append(f"frozen.idx: run {run_id} ends at {end}, frozen.bin has {len(blob)}")
            continue
        while p < end:
            (t, loop, status, path, n_a, n_cl, n_true, flags, m_status, lam, absc, margin,
             resid) = struct.unpack_from("<d8B4d", blob, p)
            p += 48

            def eig(n):
                nonlocal p
                v = [struct.unpack_from("<2f", blob, p + 8 * k) for k in range(n)]
                p += 8 * n
                return v
            e = dict(run_id=run_id, t=t, loop=loop, riccati_status=status, riccati_path=path,
                     Lambda=lam, cl_abscissa=absc, certificate_margin=margin,
                     riccati_rel_residual=resid, A=eig(n_a), cl=eig(n_cl))
            if flags & 1:
                e["true_computed"] = 1
                e["true_cl_abscissa"], e["true_certificate_margin"] = struct.unpack_from(
                    "<2d", blob, p)
                p += 16
                e["true"] = eig(n_true)
            else:  # no true section: the true loop is the believed one (docs/results-format.md)
                e["true_computed"] = 0
                e["true_cl_abscissa"], e["true_certificate_margin"] = absc, margin
                e["true"] = e["cl"]
            if flags & 2:
                e["margins_status"] = m_status
                e.update(zip(MARGIN_NAMES, struct.unpack_from("<15d", blob, p)))
                p += 120
            else:
                e["margins_status"] = 0
                e.update((n, math.nan) for n in MARGIN_NAMES)
            out.append(e)
        if p != end:
            problems.append(f"frozen.bin: run {run_id}'s records end at {p}, index says {end}")
    return out


def check_frozen(results, frozen):
    records = decode_frozen(results)
    if len(frozen) != len(records):
        problems.append(f"/frozen has {len(frozen)} rows, frozen.bin {len(records)} records")
        return 0
    scalars = ["run_id", "t", "loop", "riccati_status", "riccati_path", "Lambda",
               "cl_abscissa", "certificate_margin", "riccati_rel_residual", "true_computed",
               "true_cl_abscissa", "true_certificate_margin", "margins_status"] + MARGIN_NAMES
    for name in scalars:
        column = frozen[name]
        for r, e in enumerate(records):
            if not same(column[r], e[name]):
                problems.append(f"/frozen row {r} {name}: {column[r]!r} != frozen.bin {e[name]!r}")
    for key in ("A", "cl", "true"):
        re, im, n = frozen[f"eig_{key}_re"], frozen[f"eig_{key}_im"], frozen[f"n_eig_{key}"]
        if re.dtype != np.float32 or re.ndim != 2:
            problems.append(f"/frozen eig_{key}_re: dtype {re.dtype}, shape {re.shape}")
            continue
        width = re.shape[1]
        if width != max([1] + [len(e[key]) for e in records]):
            problems.append(f"/frozen eig_{key}: {width} slots, the longest record has "
                            f"{max(len(e[key]) for e in records)}")
        for r, e in enumerate(records):
            v = e[key]
            if n[r] != len(v):
                problems.append(f"/frozen row {r} n_eig_{key}: {n[r]} != {len(v)}")
                continue
            for k in range(width):
                want = v[k] if k < len(v) else (math.nan, math.nan)
                if not (same(re[r, k], want[0]) and same(im[r, k], want[1])):
                    problems.append(f"/frozen row {r} eig_{key}[{k}]: "
                                    f"{re[r, k]}+{im[r, k]}j != {want}")
    return len(records)


def flatten(value, name, out):
    """manifest.json as attributes, by the rules of docs/results-format.md ("HDF5 export")."""
    if isinstance(value, dict):
        for k, v in value.items():
            flatten(v, f"{name}.{k}" if name else k, out)
    elif isinstance(value, list):
        if not value:
            return
        if all(isinstance(v, str) for v in value):
            out[name] = ("str[]", value)
        elif all(isinstance(v, bool) for v in value):
            out[name] = ("u8[]", [int(v) for v in value])
        elif all(v is None or (isinstance(v, (int, float)) and not isinstance(v, bool))
                 for v in value) and any(v is not None for v in value):
            if all(isinstance(v, int) for v in value):
                out[name] = ("i64[]" if all(v < 2**63 for v in value) else "u64[]", value)
            else:
                out[name] = ("f64[]", [math.nan if v is None else float(v) for v in value])
        else:
            for i, v in enumerate(value):
                flatten(v, f"{name}.{i}", out)
    elif isinstance(value, bool):
        out[name] = ("u8", int(value))
    elif isinstance(value, str):
        out[name] = ("str", value)
    elif isinstance(value, int):
        out[name] = ("i64" if value < 2**63 else "u64", value)
    else:
        out[name] = ("f64", math.nan if value is None else float(value))


def check_attributes(results, attrs):
    text_json = open(os.path.join(results, "manifest.json"), encoding="utf-8").read()
    expected = {}
    flatten(json.loads(text_json), "", expected)
    names = set(attrs.keys())
    if names != set(expected) | EXTRA_ATTRIBUTES:
        problems.append(f"root attributes: missing {sorted(set(expected) - names)}, "
                        f"unexpected {sorted(names - set(expected) - EXTRA_ATTRIBUTES)}")
    if attrs.get("manifest_json") != text_json:
        problems.append("manifest_json is not manifest.json's text")
    if attrs.get("export_format") != "icestab-hdf5-1":
        problems.append(f"export_format {attrs.get('export_format')!r}")
    dtypes = {"i64": np.int64, "u64": np.uint64, "f64": np.float64, "u8": np.uint8}
    for name, (kind, want) in expected.items():
        if name not in attrs:
            continue
        got = attrs[name]
        base = kind.rstrip("[]")
        if base == "str":
            ok = (list(got) == want) if kind.endswith("[]") else got == want
        else:
            arr = np.asarray(got)
            ok = arr.dtype == dtypes[base] and arr.ndim == (1 if kind.endswith("[]") else 0)
            values = arr.tolist() if kind.endswith("[]") else [arr.item()]
            wants = want if kind.endswith("[]") else [want]
            ok = ok and len(values) == len(wants) and all(same(a, b) for a, b in zip(values, wants))
        if not ok:
            problems.append(f"attribute {name}: {got!r} ({kind} expected) != manifest {want!r}")
    return len(expected)


def main():
    results, path = sys.argv[1], sys.argv[2]
    with h5py.File(path, "r") as f:
        n_runs = check_runs(results, f["runs"][...])
        n_frozen = check_frozen(results, f["frozen"][...])
        n_attrs = check_attributes(results, f.attrs)
    if problems:
        print(f"FAIL: {path} disagrees with {results} ({len(problems)} differences):")
        for p in problems[:40]:
            print("  " + p)
        sys.exit(1)
    if n_runs == 0 or n_frozen == 0 or n_attrs == 0:
        sys.exit(f"FAIL: nothing compared ({n_runs} runs, {n_frozen} frozen rows, "
                 f"{n_attrs} attributes)")
    print(f"{path}: {n_runs} runs, {n_frozen} frozen rows and {n_attrs} manifest attributes "
          f"equal to runs.csv, frozen.bin and manifest.json")


main()
