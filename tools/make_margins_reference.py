#!/usr/bin/python3
# SPDX-License-Identifier: GPL-3.0-or-later
"""Reference robustness margins (docs/margins.md) for tests/control/margins_test.cpp, computed
with numpy/scipy independently of icestab's margins code: frequency responses on a dense
logarithmic grid, every sign change refined by scipy.optimize.brentq, every grid peak of the
disk-margin functions refined by scipy.optimize.minimize_scalar, and mu computed as
inf_d sigma_max(D M D^-1) by a bounded scalar minimisation over ln d with an SVD per point.

Loops:
  * a sample of the paper's frozen full-structure ARS-LQR designs of fig11_climb "full", from
    `icestab simulate campaigns/paper/fig11_climb.toml --dump-frozen FILE`. The loop broken at
    the plant inputs is taken in its LQR form L(s) = Kbar (sI - Abar)^-1 Bbar (the design
    model is the plant; docs/margins.md shows it equals the implemented controller around the
    plant), not the plant/controller composition the C++ code uses.
  * the spinning satellite of Seiler, Packard & Gahinet (2020), a = 10.

Sampled loops (second output file): the same sample of designs implemented with a zero-order
hold, L(z) = K (zI - Phi)^-1 Gamma with (Phi, Gamma) = scipy.signal.cont2discrete((Abar, Bbar),
T, "zoh"), T = 0.02 s; margins on the unit circle z = exp(jwT), w in (0, pi/T], by the same dense
grid in w (plus the Nyquist point z = -1 itself) and refinement, directly in z (no bilinear map).

Usage: /usr/bin/python3 tools/make_margins_reference.py DUMP.jsonl \
         tests/reference/margins_scipy.txt tests/reference/margins_discrete_scipy.txt
"""
import json
import math
import sys

import numpy as np
import scipy
import scipy.optimize as so
import scipy.signal as ss

# rad/s, 4000 points per decade, offset so that no point falls on a pole at a round frequency
GRID = np.logspace(-10, 4, 14 * 4000 + 1) * (1.0 + math.pi * 1e-7)
SAMPLE_EVERY = 30                          # every 30th design of the run, and the last


SAMPLE_PERIOD = 0.02                      # s, the sampled loops' hold
# The sample period of the loop being analysed (None: continuous). Set by discrete_margins.
_T = None


def response(A, B, C, D, w):
    """L(jw) (continuous) or L(exp(jwT)) (sampled, _T set) for an array of frequencies:
    shape (len(w), 2, 2). z - 1 is formed as expm1(jwT) so that low frequencies keep their
    digits beside an integrator's eigenvalue at z = 1."""
    n = A.shape[0]
    if _T is None:
        M = 1j * w[:, None, None] * np.eye(n)[None] - A[None]
    else:
        zm1 = np.expm1(1j * w * _T)
        M = zm1[:, None, None] * np.eye(n)[None] - (A - np.eye(n))[None]
    X = np.linalg.solve(M, np.broadcast_to(B, (len(w),) + B.shape))
    return C[None] @ X + D[None]


def grid():
    """The frequency grid: the continuous one, or its part below the Nyquist frequency."""
    if _T is None:
        return GRID
    return GRID[GRID < math.pi / _T * (1 - 1e-9)]


def channel(L, i):
    """Loop-at-a-time L_i = L_ii - L_ij L_ji / (1 + L_jj), the other loop closed."""
    j = 1 - i
    return L[..., i, i] - L[..., i, j] * L[..., j, i] / (1.0 + L[..., j, j])


def refine_roots(f, w, values):
    roots = []
    for k in np.nonzero(np.sign(values[:-1]) * np.sign(values[1:]) < 0)[0]:
        roots.append(so.brentq(f, w[k], w[k + 1], xtol=1e-300, rtol=4 * np.finfo(float).eps,
                               maxiter=500))
    return roots


def channel_margins(sys_, i):
    A, B, C, D = sys_
    Li = lambda w: channel(response(A, B, C, D, np.atleast_1d(w)), i)
    G = grid()
    l = Li(G)
    out = {}
    # Gain crossovers: sign changes of ln|L_i|.
    wc_all = refine_roots(lambda w: math.log(abs(Li(w)[0])), G, np.log(np.abs(l)))
    pm_best, wc_best, delay = math.inf, math.nan, math.inf
    for w in wc_all:
        v = Li(w)[0]
        pm = math.atan2(-v.imag, -v.real)
        if abs(pm) < abs(pm_best):
            pm_best, wc_best = pm, w
        delay = min(delay, (pm if pm >= 0 else pm + 2 * math.pi) / w)
    out["pm_deg"] = math.degrees(pm_best) if math.isfinite(pm_best) else math.inf
    out["wc"] = wc_best
    out["delay_margin_s"] = delay
    # Phase crossovers: sign changes of Im L_i / |L_i| where Re L_i < 0.
    pc = refine_roots(lambda w: (lambda v: v.imag / abs(v))(Li(w)[0]), G, l.imag / np.abs(l))
    if _T is not None:
        pc.append(math.pi / _T)  # z = -1: L_i is real there
    low, high, w_low, w_high = -math.inf, math.inf, math.nan, math.nan
    for w in pc:
        v = Li(w)[0]
        if v.real >= 0:
            continue
        k_db = 20 * math.log10(1.0 / abs(v))
        if k_db < 0 and k_db > low:
            low, w_low = k_db, w
        if k_db >= 0 and k_db < high:
            high, w_high = k_db, w
    out["gm_low_db"], out["gm_high_db"] = low, high
    out["w_gm_low"], out["w_gm_high"] = w_low, w_high
    return out


def mu_svd(M):
    """mu of a 2x2 complex M over diag(d1, d2) by D-scaling, inf_d sigma_max(D M D^-1)."""
    def smax(x):
        d = math.exp(x)
        X = np.array([[M[0, 0], d * M[0, 1]], [M[1, 0] / d, M[1, 1]]])
        return np.linalg.svd(X, compute_uv=False)[0]
    best = min((smax(x), x) for x in np.linspace(-40, 40, 161))
    r = so.minimize_scalar(smax, bounds=(best[1] - 0.5, best[1] + 0.5), method="bounded",
                           options={"xatol": 1e-12})
    return min(r.fun, best[0])


def disk_margins(sys_):
    """Peaks of |S_ii - 1/2| (per channel) and mu(S - I/2) over the grid, refined."""
    A, B, C, D = sys_
    def M_of(w):
        L = response(A, B, C, D, np.atleast_1d(w))
        S = np.linalg.inv(np.eye(2)[None] + L)
        return S - 0.5 * np.eye(2)[None]
    G = grid()
    M = M_of(G)
    # On the grid mu is located by the two-block formula's equivalent D-scaling bound
    # evaluated coarsely; the peak itself is then refined with mu_svd.
    fro = (np.abs(M[:, 0, 0]) ** 2 + np.abs(M[:, 1, 1]) ** 2
           + 2 * np.abs(M[:, 0, 1]) * np.abs(M[:, 1, 0]))
    det = np.abs(M[:, 0, 0] * M[:, 1, 1] - M[:, 0, 1] * M[:, 1, 0])
    mu_grid = np.sqrt(0.5 * (fro + np.sqrt(np.maximum(fro ** 2 - 4 * det ** 2, 0))))
    funcs = [
        (np.abs(M[:, 0, 0]), lambda w: abs(M_of(w)[0, 0, 0])),
        (np.abs(M[:, 1, 1]), lambda w: abs(M_of(w)[0, 1, 1])),
        (mu_grid, lambda w: mu_svd(M_of(w)[0])),
    ]
    alphas = []
    for grid_values, f in funcs:
        k = int(np.argmax(grid_values))
        peak, w_peak = grid_values[k], G[k]
        if 0 < k < len(G) - 1:
            r = so.minimize_scalar(lambda x: -f(math.exp(x)),
                                   bounds=(math.log(G[k - 1]), math.log(G[k + 1])),
                                   method="bounded", options={"xatol": 1e-10})
            peak, w_peak = -r.fun, math.exp(r.x)
        if _T is None:
            # The limit at s = infinity: S = (I + D)^-1.
            Minf = np.linalg.inv(np.eye(2) + D) - 0.5 * np.eye(2)
            w_end = math.inf
        else:
            Minf = M_of(math.pi / _T)[0]  # z = -1, the end of the unit circle's half
            w_end = math.pi / _T
        at_inf = [abs(Minf[0, 0]), abs(Minf[1, 1]), mu_svd(Minf)][len(alphas)]
        if at_inf >= peak:
            peak, w_peak = at_inf, w_end
        alphas.append((1.0 / peak, w_peak))
    return alphas


def lqr_loop(d):
    """L(s) = Kbar (sI - Abar)^-1 Bbar as (A, B, C, D)."""
    A = np.array(d["Abar"], dtype=float)
    B = np.array(d["Bbar"], dtype=float)
    K = np.array(d["K"], dtype=float)
    return A, B, K, np.zeros((2, 2))


def satellite(a=10.0):
    """Seiler, Packard & Gahinet (2020): P = [[s - a^2, a(s+1)], [-a(s+1), s - a^2]]
    / (s^2 + a^2), K = I; minimal realization x' = [[0, a], [-a, 0]] x + u,
    y = [[1, a], [-a, 1]] x."""
    A = np.array([[0.0, a], [-a, 0.0]])
    return A, np.eye(2), np.array([[1.0, a], [-a, 1.0]]), np.zeros((2, 2))


def fmt(x):
    if isinstance(x, float) and math.isinf(x):
        return "inf" if x > 0 else "-inf"
    if isinstance(x, float) and math.isnan(x):
        return "nan"
    return repr(float(x))


def write_matrix(f, name, M):
    f.write(f"{name} {M.shape[0]} {M.shape[1]}\n")
    for row in M:
        f.write(" ".join(repr(float(v)) for v in row) + "\n")


def margins(sys_):
    res = {}
    for i, ch in enumerate("et"):
        for k, v in channel_margins(sys_, i).items():
            res[f"{k}_{ch}"] = v
    (ae, we), (at, wt), (a, w) = disk_margins(sys_)
    res.update(disk_alpha_e=ae, disk_w_e=we, disk_alpha_t=at, disk_w_t=wt, disk_alpha=a,
               disk_w=w)
    res["disk_gm_db"] = math.inf if a >= 2 else 20 * math.log10((2 + a) / (2 - a))
    res["disk_pm_deg"] = math.degrees(2 * math.atan(a / 2))
    return res


def closed_loop_stable(sys_):
    A, B, C, D = sys_
    Acl = A - B @ np.linalg.inv(np.eye(2) + D) @ C
    e = np.linalg.eigvals(Acl)
    return bool(np.all(np.abs(e) < 1) if _T is not None else np.all(e.real < 0))


def write_discrete(designs, out_path):
    global _T
    with open(out_path, "w") as f:
        f.write("# Sampled-loop robustness margins from tools/make_margins_reference.py "
                f"(numpy {np.__version__}, scipy {scipy.__version__}). Do not edit.\n"
                "# Format: 'case <name> dlqr', matrices Abar Bbar K of a frozen full-structure\n"
                "# design of fig11_climb \"full\" and Phi Gamma = its zero-order hold over T\n"
                "# (scipy.signal.cont2discrete), then 'expect <key> <value>' lines (T first;\n"
                "# margins of L(z) = K (zI - Phi)^-1 Gamma, frequencies in rad/s), then 'end'.\n")
        for d in designs:
            Abar, Bbar, K, _ = lqr_loop(d)
            Phi, Gam, _, _, _ = ss.cont2discrete((Abar, Bbar, np.eye(len(Abar)),
                                                  np.zeros(Bbar.shape)), SAMPLE_PERIOD, "zoh")
            sys_ = (Phi, Gam, K, np.zeros((2, 2)))
            _T = SAMPLE_PERIOD
            if not closed_loop_stable(sys_):
                _T = None
                continue
            res = margins(sys_)
            _T = None
            name = f"fig11_full_t{d['t']:g}_zoh"
            f.write(f"case {name} dlqr\n")
            for nm, M in (("Abar", Abar), ("Bbar", Bbar), ("K", K), ("Phi", Phi),
                          ("Gamma", Gam)):
                write_matrix(f, nm, M)
            f.write(f"expect T {fmt(SAMPLE_PERIOD)}\n")
            for k, v in res.items():
                f.write(f"expect {k} {fmt(v)}\n")
            f.write("end\n")
            print(name, {k: (round(v, 6) if math.isfinite(v) else v) for k, v in res.items()})


def main(dump, out_path, discrete_path=None):
    designs = [json.loads(l) for l in open(dump)]
    full = [d for d in designs if d["scenario"] == "full" and d["loop"] == "full"]
    sample = full[::SAMPLE_EVERY] + ([full[-1]] if (len(full) - 1) % SAMPLE_EVERY else [])
    if not sample:
        print("no full-structure designs in the dump")
        return 1
    with open(out_path, "w") as f:
        f.write("# Robustness margins from tools/make_margins_reference.py "
                f"(numpy {np.__version__}, scipy {scipy.__version__}). Do not edit.\n"
                "# Format: 'case <name> <kind>' (kind lqr: matrices Abar Bbar K of a frozen\n"
                "# full-structure design of fig11_climb \"full\"; kind loop: A B C D of L(s)),\n"
                "# then 'expect <key> <value>' lines, then 'end'. inf/-inf/nan as written.\n")
        cases = [("satellite", "loop", satellite())]
        cases += [(f"fig11_full_t{d['t']:g}", "lqr", lqr_loop(d)) for d in sample]
        for name, kind, sys_ in cases:
            res = margins(sys_)
            f.write(f"case {name} {kind}\n")
            A, B, C, D = sys_
            if kind == "lqr":
                write_matrix(f, "Abar", A)
                write_matrix(f, "Bbar", B)
                write_matrix(f, "K", C)
            else:
                for nm, M in (("A", A), ("B", B), ("C", C), ("D", D)):
                    write_matrix(f, nm, M)
            for k, v in res.items():
                f.write(f"expect {k} {fmt(v)}\n")
            f.write("end\n")
            print(name, {k: (round(v, 6) if math.isfinite(v) else v) for k, v in res.items()})
    if discrete_path:
        write_discrete(sample, discrete_path)
    return 0


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:4]))
