#!/usr/bin/python3
# SPDX-License-Identifier: GPL-3.0-or-later
"""Writes tests/reference/qp_cvxopt.txt: convex QPs and linear-MPC QPs solved by cvxopt.

The C++ test (tests/control/qp_test.cpp) parses this file, solves every case with icestab's
sparse QP core and compares the optimum and the solution with cvxopt's. Run with Debian's
interpreter (python3-cvxopt, python3-scipy):

    /usr/bin/python3 tools/make_qp_reference.py

Problem form (docs/qp.md): min 1/2 z'Hz + g'z  s.t.  Az = b,  l <= Cz <= u (l, u may be +-inf).
cvxopt solves it as min 1/2 z'Pz + q'z s.t. Gz <= h, Az = b with G = [C; -C] over the finite
bounds. The MPC cases are built here, independently of the C++ builder, from the MPC data
(x_{k+1} = A x_k + B u_k, stage cost x'Qx + u'Ru, terminal x_N'Px_N, input and input-rate
bounds), with the variable order z = [u_0, x_1, u_1, x_2, ..., u_{N-1}, x_N].

Draws come from numpy.random.default_rng(SEED). Every case is checked here first: cvxopt's
status, and the KKT residuals of its answer recomputed with numpy.
"""
import pathlib
import sys

import cvxopt
import numpy as np
import scipy
import scipy.linalg
from cvxopt import solvers

SEED = 20240716
OUT = pathlib.Path(__file__).resolve().parent.parent / "tests" / "reference" / "qp_cvxopt.txt"
# cvxopt's defaults (1e-7 absolute, 1e-6 relative) are too loose for a 1e-6 comparison of the
# solution; these are as tight as its dense KKT solver reaches on the cases below.
CVXOPT_OPTIONS = {"abstol": 1e-13, "reltol": 1e-13, "feastol": 1e-13, "maxiters": 200,
                  "refinement": 3, "show_progress": False}
# A case is written only if cvxopt's answer satisfies the KKT conditions to this (relative).
KKT_ACCEPT = 1e-9


def random_sparse(rng, rows, cols, density):
    mask = rng.random((rows, cols)) < density
    return np.where(mask, rng.standard_normal((rows, cols)), 0.0)


def random_qp(rng, n, p, m, density, active_pull):
    """A strictly convex QP, feasible by construction, whose minimizer leans on the bounds."""
    mh = random_sparse(rng, n, n, density)
    h = mh.T @ mh + 0.1 * np.eye(n)
    a = random_sparse(rng, p, n, density)
    for i in range(p):  # full row rank: a unit entry per row in distinct columns
        a[i, i] += 1.0
    c = random_sparse(rng, m, n, density)
    for i in range(m):
        c[i, i % n] += 1.0
    z_feas = rng.standard_normal(n)
    b = a @ z_feas
    cz = c @ z_feas
    lo = cz - rng.uniform(0.1, 1.0, m)
    hi = cz + rng.uniform(0.1, 1.0, m)
    # a quarter of the rows one-sided, some with no bound at all
    lo[rng.random(m) < 0.25] = -np.inf
    hi[rng.random(m) < 0.25] = np.inf
    g = active_pull * rng.standard_normal(n)
    return h, g, a, b, c, lo, hi


def ill_conditioned_qp(rng, n, condition):
    """Dense H = V diag(1 ... 1/condition) V' with box bounds on every variable."""
    v, _ = np.linalg.qr(rng.standard_normal((n, n)))
    h = v @ np.diag(np.logspace(0.0, -np.log10(condition), n)) @ v.T
    h = 0.5 * (h + h.T)
    g = rng.standard_normal(n)
    c = np.eye(n)
    lo = -np.ones(n)
    hi = np.ones(n)
    return h, g, np.zeros((0, n)), np.zeros(0), c, lo, hi


def random_system(rng, nx, nu, spectral_radius):
    a = rng.standard_normal((nx, nx))
    a *= spectral_radius / np.max(np.abs(np.linalg.eigvals(a)))
    b = rng.standard_normal((nx, nu))
    return a, b


def mpc_qp(a, b, q, r, p, horizon, x0, u_prev, u_min, u_max, du_min, du_max):
    """The MPC QP in the documented variable order, built from the definitions."""
    nx, nu = b.shape
    block = nu + nx
    n = horizon * block
    iu = lambda k: k * block  # noqa: E731 — index of u_k
    ix = lambda k: (k - 1) * block + nu  # noqa: E731 — index of x_k, k >= 1
    h = np.zeros((n, n))
    for k in range(horizon):
        h[iu(k):iu(k) + nu, iu(k):iu(k) + nu] = 2.0 * r
        if k >= 1:
            h[ix(k):ix(k) + nx, ix(k):ix(k) + nx] = 2.0 * q
    h[ix(horizon):ix(horizon) + nx, ix(horizon):ix(horizon) + nx] = 2.0 * p
    aeq = np.zeros((horizon * nx, n))
    beq = np.zeros(horizon * nx)
    for k in range(horizon):  # x_{k+1} - A x_k - B u_k = 0, x_0 known
        rows = slice(k * nx, (k + 1) * nx)
        aeq[rows, ix(k + 1):ix(k + 1) + nx] = np.eye(nx)
        aeq[rows, iu(k):iu(k) + nu] = -b
        if k == 0:
            beq[rows] = a @ x0
        else:
            aeq[rows, ix(k):ix(k) + nx] = -a
    c = np.zeros((2 * horizon * nu, n))
    lo = np.zeros(2 * horizon * nu)
    hi = np.zeros(2 * horizon * nu)
    for k in range(horizon):
        rows = slice(k * nu, (k + 1) * nu)
        c[rows, iu(k):iu(k) + nu] = np.eye(nu)
        lo[rows], hi[rows] = u_min, u_max
        rate = slice((horizon + k) * nu, (horizon + k + 1) * nu)
        c[rate, iu(k):iu(k) + nu] = np.eye(nu)
        if k == 0:
            lo[rate], hi[rate] = u_prev + du_min, u_prev + du_max
        else:
            c[rate, iu(k - 1):iu(k - 1) + nu] = -np.eye(nu)
            lo[rate], hi[rate] = du_min, du_max
    return h, np.zeros(n), aeq, beq, c, lo, hi


def solve_cvxopt(h, g, a, b, c, lo, hi):
    up = np.isfinite(hi)
    dn = np.isfinite(lo)
    gm = np.vstack([c[up], -c[dn]])
    hv = np.concatenate([hi[up], -lo[dn]])
    solvers.options.clear()
    solvers.options.update(CVXOPT_OPTIONS)
    args = [cvxopt.matrix(h), cvxopt.matrix(g), cvxopt.matrix(gm), cvxopt.matrix(hv)]
    if a.shape[0] > 0:
        args += [cvxopt.matrix(a), cvxopt.matrix(b)]
    sol = solvers.qp(*args)
    z = np.array(sol["x"]).ravel()
    y = np.array(sol["y"]).ravel() if a.shape[0] > 0 else np.zeros(0)
    lam = np.array(sol["z"]).ravel()
    return sol["status"], z, y, lam, gm, hv


def kkt_residual(h, g, a, b, gm, hv, z, y, lam):
    """max of the relative primal, dual and complementarity residuals of cvxopt's answer."""
    scale = 1.0 + max(np.abs(g).max(initial=0), np.abs(h @ z).max(initial=0))
    dual = np.abs(h @ z + g + a.T @ y + gm.T @ lam).max(initial=0) / scale
    primal_eq = np.abs(a @ z - b).max(initial=0) / (1.0 + np.abs(b).max(initial=0))
    slack = hv - gm @ z
    primal_in = max(0.0, -slack.min(initial=0)) / (1.0 + np.abs(hv).max(initial=0))
    comp = np.abs(np.minimum(np.maximum(slack, 0), np.maximum(lam, 0))).max(initial=0)
    return max(dual, primal_eq, primal_in, comp / scale)


def write_sparse(f, name, x):
    rows, cols = np.nonzero(x)
    f.write(f"{name} {x.shape[0]} {x.shape[1]} {len(rows)}\n")
    for i, j in zip(rows, cols):
        f.write(f"{i} {j} {x[i, j]:.17g}\n")


def write_vector(f, name, v):
    f.write(f"{name} {len(v)}\n")
    f.write(" ".join(f"{x:.17g}" for x in v) + "\n")


def write_case(f, name, kind, problem, compare_solution):
    h, g, a, b, c, lo, hi = problem
    status, z, y, lam, gm, hv = solve_cvxopt(h, g, a, b, c, lo, hi)
    res = kkt_residual(h, g, a, b, gm, hv, z, y, lam)
    if res > KKT_ACCEPT:
        sys.exit(f"{name}: cvxopt status {status}, KKT residual {res:.2e} > {KKT_ACCEPT}")
    active = int(np.sum(np.abs(gm @ z - hv) < 1e-7))
    objective = 0.5 * z @ h @ z + g @ z
    print(f"{name}: cvxopt {status}, KKT residual {res:.1e}, {active} active bounds")
    f.write(f"case {name} {kind} {int(compare_solution)} {active} {res:.2e}\n")
    write_sparse(f, "H", np.triu(h))
    write_vector(f, "g", g)
    write_sparse(f, "A", a)
    write_vector(f, "b", b)
    write_sparse(f, "C", c)
    write_vector(f, "l", lo)
    write_vector(f, "u", hi)
    write_vector(f, "z", z)
    f.write(f"objective {objective:.17g}\nend\n")


def write_mpc_case(f, rng, name, nx, nu, spectral_radius, horizon):
    a, b = random_system(rng, nx, nu, spectral_radius)
    q = np.diag(rng.uniform(0.5, 2.0, nx))
    r = np.diag(rng.uniform(0.1, 1.0, nu))
    p = scipy.linalg.solve_discrete_are(a, b, q, r)
    p = 0.5 * (p + p.T)
    x0 = 3.0 * rng.standard_normal(nx)
    u_prev = 0.1 * rng.standard_normal(nu)
    u_max = np.full(nu, 0.5)
    du_max = np.full(nu, 0.2)
    f.write(f"mpc {name} {nx} {nu} {horizon}\n")
    for label, x in (("A", a), ("B", b), ("Q", q), ("R", r), ("P", p)):
        f.write(f"{label}\n")
        for row in x:
            f.write(" ".join(f"{v:.17g}" for v in row) + "\n")
    for label, v in (("x0", x0), ("u_prev", u_prev), ("u_min", -u_max), ("u_max", u_max),
                     ("du_min", -du_max), ("du_max", du_max)):
        write_vector(f, label, v)
    problem = mpc_qp(a, b, q, r, p, horizon, x0, u_prev, -u_max, u_max, -du_max, du_max)
    write_case(f, name, "mpc", problem, True)


def main():
    rng = np.random.default_rng(SEED)
    with OUT.open("w") as f:
        f.write(f"# QP reference solutions from cvxopt {cvxopt.__version__} solvers.qp "
                f"(numpy {np.__version__}, scipy {scipy.__version__}).\n")
        f.write(f"# Generated by tools/make_qp_reference.py, seed {SEED}. Do not edit.\n")
        f.write("# 'case <name> <random|ill|mpc> <compare solution 0/1> <active bounds> "
                "<cvxopt KKT residual>', then H (upper triangle), g, A, b, C, l, u, z, objective,\n"
                "# 'end'. Sparse blocks: '<name> rows cols nnz' then 'i j value' lines. An 'mpc'\n"
                "# line before a case gives the MPC data the case's QP was built from.\n")
        for name, n, p, m, density, pull in (("random_5", 5, 2, 5, 0.6, 3.0),
                                             ("random_20", 20, 5, 20, 0.3, 5.0),
                                             ("random_60", 60, 10, 60, 0.1, 5.0),
                                             ("random_150", 150, 30, 100, 0.05, 5.0),
                                             ("random_40_weak_pull", 40, 8, 30, 0.1, 0.1)):
            write_case(f, name, "random", random_qp(rng, n, p, m, density, pull), True)
        # The solution of an ill-conditioned problem is not determined to 1e-6 along H's weak
        # directions; the optimum is, and is what the test compares.
        write_case(f, "ill_conditioned_1e10", "ill", ill_conditioned_qp(rng, 30, 1e10), False)
        for name, radius, horizon in (("mpc_stable_10", 0.9, 10), ("mpc_stable_100", 0.9, 100),
                                      ("mpc_unstable_10", 1.1, 10),
                                      ("mpc_unstable_100", 1.1, 100)):
            write_mpc_case(f, rng, name, 4, 2, radius, horizon)


if __name__ == "__main__":
    main()
