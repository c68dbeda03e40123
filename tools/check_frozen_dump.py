#!/usr/bin/python3
# SPDX-License-Identifier: GPL-3.0-or-later
"""Recomputes every frozen-time ARS-LQR design of an `icestab simulate --dump-frozen FILE`
dump with scipy, independently of icestab's Riccati solver:

  P' = solve_continuous_are(Abar + Lambda I, Bbar, Q, R),  K = R^-1 Bbar' P'

and checks K against the dumped gain, and that every eigenvalue of Abar - Bbar K has real part
below -Lambda (the certificate). Exit 0 when every design agrees, 1 otherwise.
Run with Debian's python3 (scipy): /usr/bin/python3 tools/check_frozen_dump.py FILE
"""
import json
import sys

import numpy as np
import scipy.linalg as sl

# K agrees to this relative tolerance: the CAREs of the paper's weights have condition
# estimates up to ~1e15 (docs/controller.md), so the bound on P's accuracy is loose; measured
# agreement is ~1e-8 (fig11, fig12), and 1e-6 leaves margin. The certificates are checked
# exactly.
K_RTOL = 1e-6


def main(path):
    bad = 0
    n = 0
    worst = 0.0
    with open(path) as f:
        for line in f:
            d = json.loads(line)
            A = np.array(d["Abar"], dtype=float)
            B = np.array(d["Bbar"], dtype=float)
            Q = np.array(d["Q"], dtype=float)
            R = np.array(d["R"], dtype=float)
            lam = float(d["Lambda"])
            K = np.array(d["K"], dtype=float)
            As = A + lam * np.eye(A.shape[0])
            try:
                P = sl.solve_continuous_are(As, B, Q, R)
            except Exception as e:  # noqa: BLE001 - report any scipy failure
                print(f"t={d['t']} {d['loop']}: scipy failed: {e}")
                bad += 1
                continue
            K_ref = np.linalg.solve(R, B.T @ P)
            rel = np.linalg.norm(K - K_ref) / max(np.linalg.norm(K_ref), 1e-300)
            eig = np.linalg.eigvals(A - B @ K)
            cert = np.max(eig.real) < -lam
            n += 1
            worst = max(worst, rel)
            if rel > K_RTOL or not cert:
                bad += 1
                print(f"t={d['t']} {d['loop']}: |K - K_scipy|/|K_scipy| = {rel:.3g}, "
                      f"max Re eig = {np.max(eig.real):.6g}, -Lambda = {-lam:.6g}")
    print(f"{n} designs checked, {bad} disagree; worst relative K difference {worst:.3g}")
    return 0 if bad == 0 and n > 0 else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
