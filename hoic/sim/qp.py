"""The contact-model QP of Sec. 3.2 (Eq. 10-13) and its exact solver.

Problem (one object, n = 4 P pyramid-edge multipliers, 6 wrench rows)::

    minimise  E(l) = ||J l - b||^2 + q . l      subject to  l >= 0

with J (6, n) the wrench of every pyramid edge (force rows, then torque rows about the centre of
mass), b (6,) the target wrench (f_target, tau_target) and q (n,) >= 0 the E_rel linear term.
E_force + E_torque = ||J l - b||^2; E_rel = q . l.

Why not a generic QP: the Hessian 2 J^T J has rank <= 6 however many contacts there are. The
Lagrangian dual of the problem lives in the 6-D wrench space: the residual wrench
w = b - J l is the Euclidean projection of b onto the polyhedron {w : J_k . w <= q_k / 2}. That
is a least-distance program (LDP), which Lawson & Hanson (1974, ch. 23) turn *exactly* into a
non-negative least-squares problem with only 7 rows:

    min_u ||E u - e_7||,  u >= 0,   E = [[-J], [h^T]] (7, n),   h = J^T b - q / 2.

Its solution u gives the primal multipliers l = u / (1 - h . u), which satisfy the KKT conditions
of the original QP (see ``kkt_violation``; proof in the docstring of ``solve``). The 7-row NNLS is
solved by Lawson-Hanson's active-set method, compiled with numba (``_lawson_hanson``), so there is
no tolerance to tune and no regulariser: the residual wrench (the only thing the physics reward
uses) is the unique optimum. The multipliers themselves need not be unique (4 edges of one point
span only a 3-D force cone); the solver returns a basic solution with at most 7 non-zeros.

OSQP (``solve_osqp``) is kept as the independent cross-check (tests, benchmarks/qp.py).
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np
import scipy.sparse as sp

_E7 = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0])  # right-hand side of the LDP's NNLS
# below this target-wrench norm (N, N m) the problem is treated as b = 0, whose optimum is l = 0
_TINY = 1e-12


@dataclass(frozen=True)
class QPSolution:
    """Optimum of E(l) = ||J l - b||^2 + q . l, l >= 0.

    Attributes:
        lambdas: (n,) pyramid-edge multipliers l >= 0 (N).
        residual: (6,) b - J l: residual force (N) then residual torque (N m).
        energy: E at the optimum (E_force + E_torque + E_rel).
        e_rel: q . l at the optimum.
    """

    lambdas: np.ndarray
    residual: np.ndarray
    energy: float
    e_rel: float


# how many NNLS solves each path finished (Lawson-Hanson, then the fallbacks); benchmarks/qp.py reports it
SOLVER_STATS = {"lawson_hanson": 0, "active_set": 0, "osqp": 0}
_KKT_TOL = 1e-9  # on the NNLS gradient E^T (f - E u), whose entries are O(1) in the scaled units


def _is_optimal(E: np.ndarray, f: np.ndarray, u: np.ndarray) -> bool:
    """KKT certificate of min ||E u - f||, u >= 0: w = E^T (f - E u) <= tol, and ~0 where u > 0."""
    w = (f - E @ u) @ E
    return bool(
        u.min(initial=0.0) >= 0.0 and w.max(initial=0.0) <= _KKT_TOL and np.all(np.abs(w[u > 0]) <= _KKT_TOL)
    )


def _nnls_active_set(E: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Lawson-Hanson NNLS in numpy with SVD-based least squares on the passive set: slower than
    SciPy's but robust to the exactly rank-deficient passive sets of symmetric scenes."""
    m, n = E.shape
    u = np.zeros(n)
    passive = np.zeros(n, bool)
    for _ in range(5 * n + 10):
        w = (f - E @ u) @ E
        w[passive] = -np.inf
        j = int(np.argmax(w))
        if w[j] <= _KKT_TOL or passive.sum() >= m:
            break
        passive[j] = True
        while True:
            z = np.zeros(n)
            z[passive] = np.linalg.lstsq(E[:, passive], f, rcond=None)[0]
            if np.all(z[passive] > 0):
                u = z
                break
            neg = passive & (z <= 0)
            alpha = np.min(u[neg] / (u[neg] - z[neg]))
            u = u + alpha * (z - u)
            passive &= u > 1e-15 * max(1.0, float(u.max()))
            u[~passive] = 0.0
    return u


def _nnls_osqp(E: np.ndarray, f: np.ndarray) -> np.ndarray:
    import osqp

    n = E.shape[1]
    solver = osqp.OSQP()
    P = sp.csc_matrix(np.triu(E.T @ E))
    solver.setup(P, -(E.T @ f), sp.eye(n, format="csc"), np.zeros(n), np.full(n, np.inf), verbose=False,
                 eps_abs=1e-12, eps_rel=1e-12, polishing=True, max_iter=200000)  # fmt: skip
    return np.maximum(solver.solve(raise_error=False).x, 0.0)


# Why hand-written: every environment's contact QP is a separate 7-row NNLS, about 40 per policy
# step, and SciPy's compiled NNLS costs a Python call with its own checks and allocations each
# (most of the QP's share of the env step); no library offers a batched NNLS. One numba loop over
# the problems runs Lawson & Hanson's algorithm (Solving Least Squares Problems, ch. 23) with the
# passive set's least squares by Gram-Schmidt QR (twice, for orthogonality): at most 7 columns.
@numba.njit(cache=True)
def _dot7(a, b) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3] + a[4] * b[4] + a[5] * b[5] + a[6] * b[6]


@numba.njit(cache=True)
def _passive_least_squares(ET, s, idx, k, f, z, Q, R, v) -> bool:
    """z[:k] = argmin ||A z - f|| with A's columns ET[s + idx[:k]] (7,); False if A is (numerically)
    rank-deficient, which Lawson-Hanson never produces in exact arithmetic (the fallback takes it).
    Q (7, 7), R (7, 7), v (7,) are scratch (explicit loops: no temporaries in the inner loop)."""
    for i in range(k):
        col = ET[s + idx[i]]
        for m in range(7):
            v[m] = col[m]
            R[m, i] = 0.0
        n0 = np.sqrt(_dot7(v, v))
        for _ in range(2):
            for p in range(i):
                c = _dot7(Q[p], v)
                R[p, i] += c
                for m in range(7):
                    v[m] -= c * Q[p, m]
        nv = np.sqrt(_dot7(v, v))
        if not nv > 1e-12 * n0:
            return False
        R[i, i] = nv
        for m in range(7):
            Q[i, m] = v[m] / nv
    for i in range(k - 1, -1, -1):
        acc = _dot7(Q[i], f)
        for p in range(i + 1, k):
            acc -= R[i, p] * z[p]
        z[i] = acc / R[i, i]
    return True


@numba.njit(cache=True)
def _lawson_hanson(ET, s, e, f, u, tol, passive, scratch) -> bool:
    """min ||E u - f||, u >= 0 with E = ET[s:e].T (7 rows); writes u[s:e]; True when it stopped
    at an optimum by its own test (the caller still checks the KKT certificate). ``passive``
    (>= e - s,) bool and ``scratch`` (17, 7) are work space."""
    n = e - s
    Q, R = scratch[:7], scratch[7:14]
    z, r, v = scratch[14], scratch[15], scratch[16]
    idx = np.empty(7, np.int64)
    k = 0
    for j in range(n):
        u[s + j] = 0.0
        passive[j] = False
    for _ in range(3 * n + 30):
        for m in range(7):
            r[m] = f[m]
        for i in range(k):
            c, ui = ET[s + idx[i]], u[s + idx[i]]
            for m in range(7):
                r[m] -= ui * c[m]
        best, best_w = -1, tol
        for j in range(n):
            if not passive[j]:
                w = _dot7(ET[s + j], r)
                if w > best_w:
                    best, best_w = j, w
        if best < 0 or k == 7:
            return True
        idx[k] = best
        passive[best] = True
        k += 1
        while True:  # the inner loop: keep the passive set's least squares feasible
            if not _passive_least_squares(ET, s, idx, k, f, z, Q, R, v):
                return False
            feasible = True
            alpha = 1.0
            for i in range(k):
                if z[i] <= 0.0:
                    feasible = False
                    ui = u[s + idx[i]]
                    a = ui / (ui - z[i])
                    if a < alpha:
                        alpha = a
            if feasible:
                for i in range(k):
                    u[s + idx[i]] = z[i]
                break
            kept = 0
            for i in range(k):
                j = idx[i]
                ui = u[s + j] + alpha * (z[i] - u[s + j])
                if ui > 1e-15:
                    u[s + j] = ui
                    idx[kept] = j
                    kept += 1
                else:
                    u[s + j] = 0.0
                    passive[j] = False
            k = kept
            if k == 0:
                break
    return False


@numba.njit(cache=True)
def _ldp_matrices(J, b, q, starts, stops, tiny, ET, scale) -> None:
    """Each problem's LDP matrix, transposed: ET[j] = (-J[:, j], (J[:, j] . b_i - q_j / 2) / ||b_i||)
    for its columns j, and scale[i] = ||b_i|| (solved in units where ||b|| = 1, see ``solve``)."""
    for i in range(len(b)):
        bb = 0.0
        for m in range(6):
            bb += b[i, m] * b[i, m]
        scale[i] = np.sqrt(bb)
        inv = 1.0 / scale[i] if scale[i] > tiny else 1.0
        for j in range(starts[i], stops[i]):
            h = 0.0
            for m in range(6):
                ET[j, m] = -J[m, j]
                h += J[m, j] * b[i, m]
            ET[j, 6] = (h - 0.5 * q[j]) * inv


@numba.njit(cache=True)
def _lawson_hanson_blocks(ET, starts, stops, todo, f, u, tol, ok) -> None:
    """``_lawson_hanson`` for the problems ``todo``, problem i owning rows starts[i]:stops[i]."""
    longest = 0
    for t in range(len(todo)):
        longest = max(longest, stops[todo[t]] - starts[todo[t]])
    passive = np.empty(longest, np.bool_)
    scratch = np.empty((17, 7))
    for t in range(len(todo)):
        i = todo[t]
        ok[t] = _lawson_hanson(ET, starts[i], stops[i], f, u, tol, passive, scratch)


@numba.njit(cache=True)
def _finish_blocks(J, b, q, ET, starts, stops, scale, todo, ok, u, kkt_tol, tiny,
                   lam, residual, e_rel, energy, bad):  # fmt: skip
    """For the problems ``todo``, with ``u`` their NNLS answers and ``ok`` whether each stopped at
    its own optimum: the KKT certificate of min ||E u - e_7||, u >= 0 (w = E^T (e_7 - E u) <= tol,
    |w| <= tol where u > 0, u >= 0; a failure sets ``bad``), then l = u ||b|| / (1 - h . u), the
    residual b - J l, E_rel = q . l and the energy, written into lam, residual, e_rel, energy."""
    r = np.empty(7)
    for t in range(len(todo)):
        i = todo[t]
        s, e = starts[i], stops[i]
        for m in range(6):
            r[m] = 0.0
        r[6] = 1.0
        for j in range(s, e):
            for m in range(7):
                r[m] -= ET[j, m] * u[j]
        fail = not ok[t]
        hu = 0.0
        for j in range(s, e):
            w = _dot7(ET[j], r)
            if w > kkt_tol or u[j] < 0.0 or (u[j] > 0.0 and abs(w) > kkt_tol):
                fail = True
            hu += ET[j, 6] * u[j]
        bad[i] = fail
        factor = scale[i] / (1.0 - hu) if scale[i] > tiny else 0.0
        er = 0.0
        for m in range(6):
            residual[i, m] = b[i, m]
        for j in range(s, e):
            lam[j] = u[j] * factor
            er += q[j] * lam[j]
            for m in range(6):
                residual[i, m] -= J[m, j] * lam[j]
        e_rel[i] = er
        en = er
        for m in range(6):
            en += residual[i, m] ** 2
        energy[i] = en


# the entering test of Lawson-Hanson (w_j > tol): above the rounding of w (dependent columns of
# one pyramid reach 1e-12) and below the KKT certificate's _KKT_TOL, so what stops passes it
_ENTER_TOL = 1e-11


def _nnls_fallback(E: np.ndarray, f: np.ndarray) -> np.ndarray:
    u = _nnls_active_set(E, f)
    if _is_optimal(E, f, u):
        SOLVER_STATS["active_set"] += 1
        return u
    SOLVER_STATS["osqp"] += 1
    return _nnls_osqp(E, f)


def solve(J: np.ndarray, b: np.ndarray, q: np.ndarray | None = None) -> QPSolution:
    """Exact solution of min ||J l - b||^2 + q . l subject to l >= 0 (Eq. 10).

    Args:
        J: (6, n) wrench of each unit multiplier (force rows 0-2, torque rows 3-5).
        b: (6,) target wrench.
        q: (n,) linear term (E_rel); None means zero. Must be >= 0 (E_rel's q always is), which
            makes the problem bounded and l = 0 feasible with E <= ||b||^2.

    Why it is exact: write x = -J l. KKT of the LDP min 1/2 ||x||^2 s.t. G x >= h with
    G = -J^T, h = J^T b - q/2 is x = G^T mu, mu >= 0, mu . (G x - h) = 0, G x - h >= 0; with
    mu = l this reads J^T J l - J^T b + q/2 >= 0, l . (...) = 0, i.e. exactly the KKT conditions
    of E (gradient 2 J^T (J l - b) + q). Lawson & Hanson Thm 23.4: mu = u / (1 - h . u) with u the
    7-row NNLS solution. The problem is solved in units where ||b|| = 1 (E scales as s^2 for
    b -> b/s, q -> q/s, l -> l/s), so 1 - h . u = 1 / (1 + ||J l||^2) stays well away from 0.
    """
    J = np.asarray(J, dtype=float)
    sol = solve_many(J, np.asarray(b, dtype=float)[None], q, np.array([J.shape[1]]))
    return QPSolution(sol.lambdas, sol.residual[0], float(sol.energy[0]), float(sol.e_rel[0]))


@dataclass(frozen=True)
class BatchQPSolution:
    """Optima of B independent problems whose columns are concatenated (see ``solve_many``).

    lambdas (N,), residual (B, 6), energy (B,), e_rel (B,)."""

    lambdas: np.ndarray
    residual: np.ndarray
    energy: np.ndarray
    e_rel: np.ndarray


def solve_many(J: np.ndarray, b: np.ndarray, q: np.ndarray | None, counts: np.ndarray) -> BatchQPSolution:
    """``solve`` for B independent problems in one call, e.g. one per environment.

    Args:
        J: (6, N) columns of all problems, problem i owning the next ``counts[i]`` columns.
        b: (B, 6) target wrenches. q: (N,) >= 0 or None. counts: (B,) ints (0 allowed).

    The LDP matrices (``_ldp_matrices``), the NNLS of every problem (``_lawson_hanson_blocks``) and
    its KKT certificate, multipliers and residuals (``_finish_blocks``) each run in one compiled
    loop over the problems; a problem whose certificate fails goes to the fallback solvers.
    benchmarks/qp.py measures it against a numpy lock-step active set over the batch and a loop of
    single calls.
    """
    J = np.asarray(J, dtype=float)
    b = np.asarray(b, dtype=float)
    counts = np.asarray(counts, dtype=np.int64)
    B, N = len(b), J.shape[1]
    q = np.zeros(N) if q is None else np.asarray(q, dtype=float)
    stops = np.cumsum(counts)
    starts = stops - counts
    # rows of the LDP matrix E (7, n) per problem, stored transposed so each block is contiguous
    ET, scale = np.empty((N, 7)), np.empty(B)
    _ldp_matrices(J, b, q, starts, stops, _TINY, ET, scale)
    u = np.zeros(N)
    todo = np.flatnonzero((counts > 0) & (scale > _TINY))
    ok = np.zeros(len(todo), np.bool_)
    _lawson_hanson_blocks(ET, starts, stops, todo, _E7, u, _ENTER_TOL, ok)
    # problems with no columns or b = 0: l = 0, and nothing explains the target
    lam, residual, e_rel = np.zeros(N), b.copy(), np.zeros(B)
    energy = np.einsum("bi,bi->b", b, b)
    bad = np.zeros(B, np.bool_)
    _finish_blocks(J, b, q, ET, starts, stops, scale, todo, ok, u, _KKT_TOL, _TINY,
                   lam, residual, e_rel, energy, bad)  # fmt: skip
    failed = np.flatnonzero(bad)
    SOLVER_STATS["lawson_hanson"] += len(todo) - len(failed)
    if len(failed):
        for i in failed:
            s, e = starts[i], stops[i]
            u[s:e] = _nnls_fallback(ET[s:e].T, _E7)
        ok[:] = True
        _finish_blocks(J, b, q, ET, starts, stops, scale, failed, ok, u, np.inf, _TINY, lam, residual, e_rel,
                       energy, bad)  # fmt: skip
    return BatchQPSolution(lam, residual, energy, e_rel)


def kkt_violation(J: np.ndarray, b: np.ndarray, q: np.ndarray | None, lambdas: np.ndarray) -> dict:
    """How far ``lambdas`` is from satisfying the KKT conditions of E (for tests and benchmarks).

    Returns a dict of non-negative scalars: ``primal`` (max of -l), ``dual`` (max of -grad, the
    multiplier of l >= 0 is the gradient itself), ``complementarity`` (max |l_k grad_k|),
    ``stationarity`` (max |grad_k| over the strictly positive l_k), all in the problem's units.
    """
    J = np.asarray(J, float)
    lam = np.asarray(lambdas, float)
    q = np.zeros(J.shape[1]) if q is None else np.asarray(q, float)
    grad = 2.0 * J.T @ (J @ lam - np.asarray(b, float)) + q
    pos = lam > 1e-9 * max(1.0, float(np.max(lam, initial=0.0)))
    return {
        "primal": float(max(0.0, -np.min(lam, initial=0.0))),
        "dual": float(max(0.0, -np.min(grad, initial=0.0))),
        "complementarity": float(np.max(np.abs(lam * grad), initial=0.0)),
        "stationarity": float(np.max(np.abs(grad[pos]), initial=0.0)),
    }


def osqp_problem(J: np.ndarray, b: np.ndarray, q: np.ndarray | None):
    """The same QP in OSQP's form, lifted with the residual z = J l - b as extra variables so that
    the Hessian is diagonal and the constraint matrix has 7 n + 6 non-zeros (much sparser than the
    dense 2 J^T J); returns (P, c, A, lower, upper) with x = (l, z)."""
    J = np.asarray(J, float)
    n = J.shape[1]
    q = np.zeros(n) if q is None else np.asarray(q, float)
    P = sp.diags(np.r_[np.zeros(n), 2.0 * np.ones(6)]).tocsc()
    c = np.r_[q, np.zeros(6)]
    A = sp.vstack(
        [sp.hstack([sp.csc_matrix(J), -sp.eye(6)]), sp.hstack([sp.eye(n), sp.csc_matrix((n, 6))])]
    ).tocsc()
    lower = np.r_[np.asarray(b, float), np.zeros(n)]
    upper = np.r_[np.asarray(b, float), np.full(n, np.inf)]
    return P, c, A, lower, upper


def solve_osqp(
    J: np.ndarray, b: np.ndarray, q: np.ndarray | None = None, check: bool = True, **settings
) -> QPSolution:
    """Reference solution by OSQP (the design's QP package): setup + solve, polished.

    ``settings`` override OSQP's (defaults here: eps_abs = eps_rel = 1e-9, polishing on).
    Raises RuntimeError if OSQP stops without the status "solved" (``check``; else returns its
    last iterate, energy NaN)."""
    import osqp

    J = np.asarray(J, float)
    n = J.shape[1]
    b = np.asarray(b, float)
    if n == 0:
        return QPSolution(np.zeros(0), b.copy(), float(b @ b), 0.0)
    opts = {"verbose": False, "eps_abs": 1e-9, "eps_rel": 1e-9, "polishing": True, "max_iter": 100000}
    opts.update(settings)
    P, c, A, lo, hi = osqp_problem(J, b, q)
    solver = osqp.OSQP()
    solver.setup(P, c, A, lo, hi, **opts)
    res = solver.solve(raise_error=False)
    unsolved = res.info.status != "solved"
    if unsolved and check:
        raise RuntimeError(f"OSQP did not solve the contact QP ({n} variables): {res.info.status}")
    lam = np.maximum(res.x[:n], 0.0)
    residual = b - J @ lam
    qv = np.zeros(n) if q is None else np.asarray(q, float)
    e_rel = float(qv @ lam)
    energy = float("nan") if unsolved else float(residual @ residual) + e_rel
    return QPSolution(lam, residual, energy, e_rel)
