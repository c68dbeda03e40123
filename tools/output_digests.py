#!/usr/bin/python3
# SPDX-License-Identifier: GPL-3.0-or-later
"""Digests of icestab's outputs, to prove that a change leaves every existing value as it was.

Runs the paper's scenario files (`icestab simulate`) and two paper campaigns (`icestab run`) into
a temporary folder and digests what they write:
  - CSV files (timeseries.csv, frozen.csv, an_ndi.csv, runs.csv, frozen.idx): one SHA-256 per
    column, keyed by the column's name, so that a later issue may add columns (frozen.idx:
    run_id only; its offsets and lengths follow from the record sizes);
  - summary.json: one digest per key (paths under the repository root are made relative first,
    so that clones in different folders agree);
  - frozen.bin: decoded record by record (docs/results-format.md, "Frozen record"), one digest
    per field over all records (t, loop, statuses, Λ, abscissa, margin, residual, each
    eigenvalue group; and the later optional sections' fields), so that new sections are new
    fields, not a changed file.
A file or column that exists in the reference must exist with the same digest; new ones are
listed, not failed.

  tools/output_digests.py --icestab build/src/cli/icestab --write tests/reference/output_digests.json
  tools/output_digests.py --icestab build/src/cli/icestab --check tests/reference/output_digests.json

Exit codes: 0 equal, 1 a digest differs or is missing, 2 a run failed.
"""
import argparse
import csv
import hashlib
import io
import json
import os
import struct
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

SCENARIO_FILES = [
    "campaigns/paper/fig09_open_loop.toml",
    "campaigns/paper/fig09_open_loop_kappa1.toml",
    "campaigns/paper/fig11_climb.toml",
    "campaigns/paper/fig12_cruise.toml",
    "campaigns/paper/table9_nominal.toml",
    "campaigns/paper/an_ndi_readings.toml",
]
CAMPAIGNS = [
    "campaigns/paper/fig13_eigenvalues.toml",
    "campaigns/paper/controller_comparison.toml",
]
CSV_NAMES = {"timeseries.csv", "frozen.csv", "an_ndi.csv", "runs.csv", "frozen.idx"}


def sha(data):
    return hashlib.sha256(data).hexdigest()


def csv_digests(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(io.StringIO(f.read())))
    header, body = rows[0], rows[1:]
    out = {"<rows>": str(len(body))}
    for j, name in enumerate(header):
        column = "\n".join(r[j] if j < len(r) else "<missing>" for r in body)
        out[name] = sha(column.encode())
    return out


MARGIN_NAMES = ["gm_low_db_e", "gm_high_db_e", "pm_deg_e", "wc_e", "delay_margin_s_e",
                "gm_low_db_t", "gm_high_db_t", "pm_deg_t", "wc_t", "delay_margin_s_t",
                "disk_alpha_e", "disk_alpha_t", "disk_alpha", "disk_gm_db", "disk_pm_deg"]


def frozen_digests(path):
    """Per-field digests of frozen.bin's records (48-byte header, eigenvalues as f32 pairs,
    flags bit 0: a true section, bit 1: a margins section)."""
    with open(path, "rb") as f:
        blob = f.read()
    fields = {}

    def add(name, text):
        fields.setdefault(name, []).append(text)

    p, n = 0, 0
    while p + 48 <= len(blob):
        t, loop, status, path_, n_plant, n_closed, n_true, flags, mstatus = struct.unpack_from(
            "<dBBBBBBBB", blob, p)
        lam, absc, margin, resid = struct.unpack_from("<dddd", blob, p + 16)
        p += 48
        for name, v in (("t", t), ("loop", loop), ("riccati_status", status),
                        ("riccati_path", path_), ("Lambda", lam), ("cl_abscissa", absc),
                        ("certificate_margin", margin), ("riccati_rel_residual", resid)):
            add(name, repr(v))
        for name, k in (("eig_A", n_plant), ("eig_cl", n_closed)):
            add(name, blob[p:p + 8 * k].hex())
            p += 8 * k
        if flags & 1:
            ta, tm = struct.unpack_from("<dd", blob, p)
            p += 16
            add("true_cl_abscissa", repr(ta))
            add("true_certificate_margin", repr(tm))
            add("eig_true", blob[p:p + 8 * n_true].hex())
            p += 8 * n_true
        if flags & 2:
            add("margins_status", repr(mstatus))
            for name in MARGIN_NAMES:
                add(name, repr(struct.unpack_from("<d", blob, p)[0]))
                p += 8
        n += 1
    out = {"<records>": str(n), "<trailing_bytes>": str(len(blob) - p)}
    for name, values in fields.items():
        out[name] = sha("\n".join(values).encode())
    return out


def relative_paths(value):
    if isinstance(value, str) and value.startswith(ROOT + os.sep):
        return os.path.relpath(value, ROOT)
    return value


def json_digests(path):
    with open(path) as f:
        doc = json.load(f)
    return {k: sha(json.dumps(relative_paths(v), sort_keys=True).encode()) for k, v in doc.items()}


def digest_tree(top, prefix):
    out = {}
    for folder, _, files in sorted(os.walk(top)):
        for name in sorted(files):
            path = os.path.join(folder, name)
            key = prefix + "/" + os.path.relpath(path, top)
            if name in CSV_NAMES:
                out[key] = csv_digests(path)
            elif name == "summary.json":
                out[key] = json_digests(path)
            elif name == "frozen.bin":
                out[key] = frozen_digests(path)
    return out


def run(cmd):
    r = subprocess.run(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    if r.returncode != 0:
        sys.stderr.write("failed (exit %d): %s\n%s" % (r.returncode, " ".join(cmd), r.stdout))
        sys.exit(2)


def compute(exe, threads):
    digests = {}
    with tempfile.TemporaryDirectory(prefix="icestab_digests_") as tmp:
        for f in SCENARIO_FILES:
            stem = os.path.splitext(os.path.basename(f))[0]
            out = os.path.join(tmp, "simulate", stem)
            run([exe, "simulate", f, "--out", out])
            digests.update(digest_tree(out, "simulate/" + stem))
        for f in CAMPAIGNS:
            stem = os.path.splitext(os.path.basename(f))[0]
            out = os.path.join(tmp, "run", stem)
            run([exe, "run", f, "--out", out, "--threads", str(threads), "--no-report"])
            for name in ("runs.csv", "frozen.idx", "frozen.bin"):
                digests.update(digest_tree_file(out, name, "run/" + stem))
    return digests


def digest_tree_file(top, name, prefix):
    path = os.path.join(top, name)
    key = prefix + "/" + name
    if name == "frozen.bin":
        return {key: frozen_digests(path)}
    digests = csv_digests(path)
    if name == "frozen.idx":
        # Offsets and lengths follow from the records' sizes, which grow when a record gains an
        # optional section; the records themselves are checked field by field in frozen.bin.
        digests.pop("offset", None)
        digests.pop("bytes", None)
    return {key: digests}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--icestab", required=True, help="the icestab executable")
    ap.add_argument("--threads", type=int, default=2)
    group = ap.add_mutually_exclusive_group(required=True)
    group.add_argument("--write", help="write the digests to this JSON file")
    group.add_argument("--check", help="compare with the digests in this JSON file")
    a = ap.parse_args()
    exe = os.path.abspath(a.icestab)
    now = compute(exe, a.threads)
    if a.write:
        with open(a.write, "w") as f:
            json.dump(now, f, indent=1, sort_keys=True)
            f.write("\n")
        print("wrote %d files' digests to %s" % (len(now), a.write))
        return 0
    with open(a.check) as f:
        ref = json.load(f)
    bad, checked, added = [], 0, []
    for path, cols in sorted(ref.items()):
        mine = now.get(path)
        if mine is None:
            bad.append("%s: missing" % path)
            continue
        for col, d in sorted(cols.items()):
            checked += 1
            if col not in mine:
                bad.append("%s: column/key %s missing" % (path, col))
            elif mine[col] != d:
                bad.append("%s: %s differs" % (path, col))
        added += ["%s: %s (new)" % (path, c) for c in sorted(set(mine) - set(cols))]
    added += ["%s (new file)" % p for p in sorted(set(now) - set(ref))]
    for line in added:
        print("  " + line)
    for line in bad:
        print("DIFFERS " + line)
    print("%d digests checked over %d files, %d differ" % (checked, len(ref), len(bad)))
    if checked == 0:
        print("no digest was checked")
        return 1
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
