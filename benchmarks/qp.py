"""Contact-model QP speed and accuracy (issue: physics core, item 4), side by side in one run.

Our exact solver (hoic.sim.qp.solve: the 6-row QP as a 7-row least-distance NNLS, Lawson-Hanson
compiled with numba) against OSQP (setup + solve per problem, as every policy step has new
contacts) on the same random contact scenes: K contacts on a 4 x 6 x 10 cm box, surface contact
model (5 extended points, 4 pyramid edges: 20 variables per contact), random motion and sliding.
The solvers take turns in passes over the same problems (ours, OSQP, ours, OSQP) so machine
noise hits both alike; each problem keeps its best time, the median over problems is reported.

Keys written to benchmarks/out/qp.json (times in microseconds of the thread's CPU time, so that
other jobs on the shared cores do not inflate them; --wall for elapsed time; medians over problems):

    qp_median_us_{20,100,200,400}vars        hoic.sim.qp.solve
    osqp_median_us_{20,...}vars              OSQP, eps 1e-6 + polishing (accurate residuals)
    osqp_default_median_us_{20,...}vars      OSQP with its default settings (eps 1e-3)
    osqp_unsolved_fraction_{20,...}vars      share of problems where OSQP (eps 1e-6) hit its
                                             iteration cap (100000) without "solved"
    osqp_over_qp_100vars                     speed-up of ours over OSQP at 100 variables
    contact_model_median_us_100vars          surface_contact_model: assembly + QP, one object
    batch_us_per_env_B{32,256}               surface_contact_model_batch, 5 contacts per env
    loop_us_per_env_B{32,256}                the same envs as a loop of single calls
    lockstep_us_per_problem_B256_100vars     lock-step numpy active set over the whole batch
    nnls_loop_us_per_problem_B256_100vars    the compiled Lawson-Hanson loop over the batch (what
                                             solve_many runs)
    max_energy_gap_vs_osqp                   max (E_osqp - E_ours) / (1 + |b|^2): >= 0, ours exact
    max_kkt_dual, max_kkt_complementarity    worst KKT violations of our solutions
    nnls_fallback_fraction                   share of NNLS solves whose Lawson-Hanson answer failed the KKT
                                             certificate and went to the numpy active set / OSQP
    host_qp_ms_B{64,4096}                    hoic.sim.qp.solve_many on B envs' problems (5 contacts
                                             each, 100 variables), wall ms per call
    device_qp_ms_B{64,4096}_{cpu,cuda}       hoic.sim.qp_torch.solve_many (Lawson-Hanson batched in
                                             torch) on the same problems, wall ms per call including
                                             the copies in and out; cuda only where a GPU is present
    device_qp_outer_steps_B{B}, device_qp_inner_steps_B{B}   its active-set steps (each is a fixed
                                             number of kernel launches: the cost on a GPU)
    device_qp_max_residual_gap_B{B}          max |residual_torch - residual_host| (N, N m)

Usage: python benchmarks/qp.py [--quick]. ``medians_100vars(repeats)`` and ``run(quick)`` are
imported by benchmarks/env.py.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from hoic.sim import contact_model as cm  # noqa: E402
from hoic.sim import qp  # noqa: E402

OUT = Path(__file__).parent / "out" / "qp.json"
GRAVITY = np.array([0.0, 0.0, -9.81])  # MuJoCo's default model.opt.gravity
HALF = np.array([0.02, 0.03, 0.05])  # box half extents (m)
MASS = 0.05
INERTIA = (
    MASS
    / 3.0
    * np.diag([HALF[1] ** 2 + HALF[2] ** 2, HALF[0] ** 2 + HALF[2] ** 2, HALF[0] ** 2 + HALF[1] ** 2])
)


def scene(rng: np.random.Generator, K: int) -> dict:
    """K contacts on random faces of the box, normals into it, random motion and sliding."""
    axis = rng.integers(0, 3, K)
    sign = rng.choice([-1.0, 1.0], K)
    p = rng.uniform(-1, 1, (K, 3)) * HALF
    p[np.arange(K), axis] = sign * HALF[axis]
    n = np.zeros((K, 3))
    n[np.arange(K), axis] = -sign
    n += 0.1 * rng.normal(size=(K, 3))
    return dict(
        points=p,
        normals=cm.unit_normals(n),
        com=0.005 * rng.normal(size=3),
        mass=MASS,
        inertia=INERTIA,
        lin_acc=2.0 * rng.normal(size=3),
        ang_vel=2.0 * rng.normal(size=3),
        ang_acc=20.0 * rng.normal(size=3),
        gravity=GRAVITY,
        rel_vel=0.05 * rng.normal(size=(K, 3)),
        rel_ang_vel=rng.normal(size=(K, 3)),
    )


def qp_data(s: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    _, J, q = cm.qp_terms(
        s["points"],
        s["normals"],
        s["com"],
        s["gravity"],
        1.0,
        s["rel_vel"],
        s["rel_ang_vel"],
        "scm",
        0.0025,
        1.0,
    )
    f, tau = cm.target_wrench(s["mass"], s["inertia"], s["lin_acc"], s["ang_vel"], s["ang_acc"], s["gravity"])
    return J, np.concatenate([f, tau]), q


# CPU time of this thread by default: the 2 cores are shared with other jobs, and time spent
# descheduled is not the solver's cost on one core (--wall measures elapsed time instead)
_CLOCK = time.thread_time


def _us(fn) -> tuple[float, object]:
    t = _CLOCK()
    out = fn()
    return (_CLOCK() - t) * 1e6, out


def compare_solvers(
    n_vars: int, count: int, seed: int = 0, repeats: int = 2, default_osqp: bool = True
) -> dict:
    """Median times of ours and OSQP (accurate and default settings) on the same problems.

    Solvers take turns in passes over all problems (ours, OSQP, OSQP default, ours, ...), as the
    env calls the QP for one environment after another; each problem keeps its best time over
    ``repeats`` passes (the machine is shared), and the median over problems is reported."""
    rng = np.random.default_rng(seed + n_vars)
    problems = [qp_data(scene(rng, n_vars // 20)) for _ in range(count)]
    solvers = {
        "ours": lambda J, b, q: qp.solve(J, b, q),
        "osqp": lambda J, b, q: qp.solve_osqp(J, b, q, check=False, eps_abs=1e-6, eps_rel=1e-6),
    }
    if default_osqp:
        solvers["default"] = _osqp_default
    best = {k: np.full(count, np.inf) for k in solvers}
    result = {}
    for _ in range(repeats):
        for name, solve in solvers.items():
            for i, (J, b, q) in enumerate(problems):
                t, result[name, i] = _us(lambda J=J, b=b, q=q, solve=solve: solve(J, b, q))
                best[name][i] = min(best[name][i], t)
    t_ours, t_osqp = best["ours"], best["osqp"]
    t_default = best.get("default", np.full(count, np.nan))
    gaps, dual, comp = [], [], []
    for i, (J, b, q) in enumerate(problems):
        ours, ref = result["ours", i], result["osqp", i]
        gaps.append((ref.energy - ours.energy) / (1.0 + b @ b))  # NaN where OSQP did not finish
        kkt = qp.kkt_violation(J, b, q, ours.lambdas)
        dual.append(kkt["dual"])
        comp.append(kkt["complementarity"])
    return {
        f"qp_median_us_{n_vars}vars": float(np.median(t_ours)),
        f"osqp_median_us_{n_vars}vars": float(np.median(t_osqp)),
        f"osqp_default_median_us_{n_vars}vars": float(np.median(t_default)),
        f"osqp_unsolved_fraction_{n_vars}vars": float(np.mean(np.isnan(gaps))),
        "_gap": float(np.nanmax(gaps)),
        "_min_gap": float(np.nanmin(gaps)),
        "_dual": float(np.max(dual)),
        "_comp": float(np.max(comp)),
    }


def _osqp_default(J, b, q):
    """OSQP with its own default tolerances; may stop short of 'solved' (then not an error here)."""
    import osqp

    P, c, A, lo, hi = qp.osqp_problem(J, b, q)
    solver = osqp.OSQP()
    solver.setup(P, c, A, lo, hi, verbose=False)
    return solver.solve(raise_error=False)


def medians_100vars(repeats: int) -> tuple[float, float]:
    """(ours, OSQP) median microseconds at 100 variables over ``repeats`` problems: the keys
    benchmarks/env.py reports (OSQP at eps 1e-6 with polishing, as in benchmarks/out/qp.json)."""
    r = compare_solvers(100, repeats, default_osqp=False)
    return r["qp_median_us_100vars"], r["osqp_median_us_100vars"]


def batch_inputs(rng: np.random.Generator, B: int, K: int) -> tuple[list[dict], dict]:
    scenes = [scene(rng, K) for _ in range(B)]
    flat = {
        k: np.concatenate([s[k] for s in scenes]) for k in ("points", "normals", "rel_vel", "rel_ang_vel")
    }
    per = {k: np.stack([s[k] for s in scenes]) for k in ("com", "inertia", "lin_acc", "ang_vel", "ang_acc")}
    args = dict(contact_env=np.repeat(np.arange(B), K), mass=np.full(B, MASS), gravity=GRAVITY, **flat, **per)
    return scenes, args


def compare_batch(B: int, repeats: int, seed: int = 0) -> dict:
    """One batched call vs a loop of single calls over the same B environments (5 contacts each)."""
    scenes, args = batch_inputs(np.random.default_rng(seed + B), B, 5)
    t_batch, t_loop = [], []
    for _ in range(repeats):
        t, out = _us(lambda: cm.surface_contact_model_batch(**args, mu=1.0))
        t_batch.append(t / B)
        t, singles = _us(lambda: [cm.surface_contact_model(**s, mu=1.0) for s in scenes])
        t_loop.append(t / B)
    worst = max(abs(out.f_res[i] - r.f_res).max() for i, r in enumerate(singles))
    assert worst < 1e-9, f"batched and single residuals differ by {worst}"
    return {
        f"batch_us_per_env_B{B}": float(np.median(t_batch)),
        f"loop_us_per_env_B{B}": float(np.median(t_loop)),
    }


def lockstep_nnls(E: np.ndarray, tol: float = 1e-11) -> np.ndarray:
    """Lawson-Hanson NNLS min ||E_b u - e_7||, u >= 0 for all B problems at once in numpy (every
    iteration is one batched add-or-step for all problems). The alternative to looping over the
    compiled NNLS that this benchmark measures; not used by the library (it does not win)."""
    B, m, N = E.shape
    rows, cols = np.arange(B)[:, None, None], np.arange(m)[None, :, None]
    idx, val, uP = np.zeros((B, m), np.int64), np.zeros((B, m), bool), np.zeros((B, m))
    passive = np.zeros((B, N), bool)
    add, done = np.ones(B, bool), np.zeros(B, bool)
    eye, Et = np.eye(m), E.transpose(0, 2, 1)
    for _ in range(3 * N + 20):
        EP = E[rows, cols, idx[:, None, :]] * val[:, None, :]  # passive columns (B, 7, 7)
        if add.any():  # outer step: the largest gradient among the zero set enters
            r = -np.matmul(EP, uP[:, :, None])[:, :, 0]
            r[:, m - 1] += 1.0
            w = np.matmul(Et, r[:, :, None])[:, :, 0]
            w[passive] = -np.inf
            j = np.argmax(w, axis=1)
            cnt = val.sum(axis=1)
            stop = add & ((w[np.arange(B), j] <= tol) | (cnt >= m))
            done |= stop
            go = np.flatnonzero(add & ~stop)
            idx[go, cnt[go]], val[go, cnt[go]], uP[go, cnt[go]] = j[go], True, 0.0
            passive[go, j[go]] = True
            EP[go, :, cnt[go]] = E[go, :, j[go]]
            add[:] = False
        if done.all():
            break
        G = np.matmul(EP.transpose(0, 2, 1), EP) + eye * ~val[:, None, :]
        z = np.linalg.solve(G, EP[:, m - 1, :, None])
        res = -np.matmul(EP, z)
        res[:, m - 1] += 1.0
        z = (z + np.linalg.solve(G, np.matmul(EP.transpose(0, 2, 1), res)))[:, :, 0]  # refinement
        feas = np.all((z > 0) | ~val, axis=1) & ~done
        uP = np.where(feas[:, None], z * val, uP)
        add = feas
        inf = np.flatnonzero(~feas & ~done)
        if len(inf):  # inner step: back to the boundary, drop the columns that reach zero
            zi, ui, vi = z[inf], uP[inf], val[inf]
            neg = vi & (zi <= 0)
            ratio = np.where(neg, ui / np.where(neg, ui - zi, 1.0), np.inf)
            alpha = ratio.min(axis=1, keepdims=True)
            un = ui + alpha * (zi - ui)
            keep = vi & (un > 1e-14) & ~(neg & (ratio <= alpha))
            bi, si = np.nonzero(vi & ~keep)
            passive[inf[bi], idx[inf[bi], si]] = False
            order = np.argsort(~keep, axis=1, kind="stable")
            idx[inf] = np.take_along_axis(idx[inf], order, axis=1)
            uP[inf] = np.take_along_axis(np.where(keep, un, 0.0), order, axis=1)
            val[inf] = np.take_along_axis(keep, order, axis=1)
    u = np.zeros((B, N))
    bi, si = np.nonzero(val)
    u[bi, idx[bi, si]] = uP[bi, si]
    return u


def compiled_nnls(E: np.ndarray) -> np.ndarray:
    """The library's compiled Lawson-Hanson loop (``hoic.sim.qp._lawson_hanson_blocks``) over the
    same B problems (the LDP matrices laid out as solve_many lays them out)."""
    B, m, N = E.shape
    ET = np.ascontiguousarray(E.transpose(0, 2, 1).reshape(B * N, m))
    starts = np.arange(B) * N
    u, ok = np.zeros(B * N), np.zeros(B, bool)
    qp._lawson_hanson_blocks(ET, starts, starts + N, np.arange(B), qp._E7, u, qp._ENTER_TOL, ok)
    return u.reshape(B, N)


def compare_lockstep(B: int, repeats: int, seed: int = 0) -> dict:
    """The same B LDP-NNLS problems (100 variables): numpy lock-step vs the compiled loop."""
    rng = np.random.default_rng(seed)
    Es = []
    for _ in range(B):
        J, b, q = qp_data(scene(rng, 5))
        Es.append(np.vstack([-J, (J.T @ b - 0.5 * q) / np.linalg.norm(b)]))
    E = np.stack(Es)
    f = np.zeros(7)
    f[6] = 1.0
    t_lock, t_loop = [], []
    for _ in range(repeats):
        t, u = _us(lambda: lockstep_nnls(E))
        t_lock.append(t / B)
        t, u2 = _us(lambda: compiled_nnls(E))
        t_loop.append(t / B)
    gap = np.abs(np.einsum("bmn,bn->bm", E, u) - np.einsum("bmn,bn->bm", E, u2)).max()
    assert gap < 1e-9, f"lock-step and compiled NNLS residuals differ by {gap}"
    return {
        f"lockstep_us_per_problem_B{B}_100vars": float(np.median(t_lock)),
        f"nnls_loop_us_per_problem_B{B}_100vars": float(np.median(t_loop)),
    }


def compare_device(B: int, repeats: int, seed: int = 0) -> dict:
    """The compiled host loop against the torch batch (CPU, and CUDA where present) on the same
    B problems; wall time, as a GPU's work is not this thread's CPU time."""
    import torch

    from hoic.sim import qp_torch

    torch.set_num_threads(1)  # one core, as the rest of this benchmark
    rng = np.random.default_rng(seed + B)
    data = [qp_data(scene(rng, 5)) for _ in range(B)]
    J = np.concatenate([d[0] for d in data], axis=1)
    b = np.stack([d[1] for d in data])
    q = np.concatenate([d[2] for d in data])
    counts = np.array([d[0].shape[1] for d in data])

    def best(fn):
        fn()  # warm-up: compilation, allocator
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            out = fn()
            times.append(time.perf_counter() - t0)
        return 1e3 * min(times), out

    out: dict = {}
    out[f"host_qp_ms_B{B}"], host = best(lambda: qp.solve_many(J, b, q, counts))
    devices = ["cpu"] + (["cuda"] if torch.cuda.is_available() else [])
    for dev in devices:
        ms, sol = best(lambda dev=dev: qp_torch.solve_many(J, b, q, counts, device=dev))
        out[f"device_qp_ms_B{B}_{dev}"] = ms
        gap = float(np.abs(sol.residual - host.residual).max())
        out[f"device_qp_max_residual_gap_B{B}"] = max(gap, out.get(f"device_qp_max_residual_gap_B{B}", 0.0))
    out[f"device_qp_outer_steps_B{B}"] = qp_torch.STATS["last_outer_steps"]
    out[f"device_qp_inner_steps_B{B}"] = qp_torch.STATS["last_inner_steps"]
    return out


def run(quick: bool = False, seed: int = 0) -> dict:
    """All keys of benchmarks/out/qp.json (see the module docstring)."""
    count = 60 if quick else 300
    out: dict = {}
    gaps, min_gaps, dual, comp = [], [], [], []
    for n_vars in (20, 100, 200, 400):
        r = compare_solvers(n_vars, count if n_vars <= 200 else count // 2, seed)
        gaps.append(r.pop("_gap"))
        min_gaps.append(r.pop("_min_gap"))
        dual.append(r.pop("_dual"))
        comp.append(r.pop("_comp"))
        out.update(r)
    out["osqp_over_qp_100vars"] = out["osqp_median_us_100vars"] / out["qp_median_us_100vars"]
    rng = np.random.default_rng(seed)
    scenes = [scene(rng, 5) for _ in range(count)]
    t_cm = [_us(lambda s=s: cm.surface_contact_model(**s, mu=1.0))[0] for s in scenes]
    out["contact_model_median_us_100vars"] = float(np.median(t_cm))
    for B in (32, 256):
        out.update(compare_batch(B, 3 if quick else 10, seed))
    out.update(compare_lockstep(256, 2 if quick else 5, seed))
    for B in (64, 4096):
        out.update(compare_device(B, 1 if quick else 3, seed))
    out["max_energy_gap_vs_osqp"] = float(max(gaps))
    out["min_energy_gap_vs_osqp"] = float(min(min_gaps))
    out["max_kkt_dual"] = float(max(dual))
    out["max_kkt_complementarity"] = float(max(comp))
    st = qp.SOLVER_STATS
    out["nnls_fallback_fraction"] = (st["active_set"] + st["osqp"]) / max(1, sum(st.values()))
    out["timing_is_cpu_time"] = float(_CLOCK is time.thread_time)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="short run (< 60 s)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--wall", action="store_true", help="time elapsed wall-clock, not thread CPU time")
    args = ap.parse_args()
    global _CLOCK
    if args.wall:
        _CLOCK = time.perf_counter
    t0 = time.perf_counter()
    out = run(args.quick, args.seed)
    print(f"{'key':44s} value")
    for k, v in out.items():
        print(f"{k:44s} {v:12.4g}")
    print(f"({time.perf_counter() - t0:.1f} s, one core of {os.cpu_count()})")
    OUT.parent.mkdir(parents=True, exist_ok=True)
    tmp = OUT.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(out, indent=2, sort_keys=True))
    os.replace(tmp, OUT)
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
