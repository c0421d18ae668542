"""The contact-model QP of ``hoic.sim.qp`` batched in torch, for thousands of worlds on one device.

Same problem, same reduction, same answer as ``hoic.sim.qp.solve_many``: each problem
``min ||J l - b||^2 + q . l, l >= 0`` becomes the 7-row NNLS ``min ||E u - e_7||, u >= 0`` of
Lawson & Hanson's least-distance program (the derivation is in ``hoic.sim.qp``), solved by their
active-set method. Why a second implementation: the compiled one walks the problems one after
another on the host, a serial cost that grows with the GPU engine's thousands of worlds; here
every problem takes one Lawson-Hanson step at the same time, as tensor operations over a padded
(B, N) layout, so the cost is the number of active-set steps of the slowest problem, not the
number of problems (benchmarks/qp.py, ``device_qp_*``).

Layout: problem i's columns are padded to the longest problem's N; ``valid`` (B, N) marks the
real ones. The passive set (at most 7 columns: E has 7 rows) is kept as slot indices (B, 7); its
least squares is solved by the normal equations in float64 with a Cholesky factorisation, and
a problem whose factorisation fails, whose inner loop does not settle or whose KKT certificate
(the same test and tolerance as the compiled solver's) fails at the end is solved again by the
host solver: the answer is exact or it is the host's.
"""

from __future__ import annotations

import numpy as np
import torch

from hoic.sim import qp

# problems certified on the device / solved again on the host, and the active-set steps the
# last batch took (its cost on a GPU: each step is a fixed number of kernel launches)
STATS = {"device": 0, "host_fallback": 0, "last_outer_steps": 0, "last_inner_steps": 0}
_SLOTS = 7  # E has 7 rows, so a passive set never holds more than 7 independent columns
_INNER_STEPS = _SLOTS + 1  # each inner step drops at least one column


def _e7(like: torch.Tensor) -> torch.Tensor:
    """The LDP's right-hand side ``qp._E7`` on ``like``'s device and dtype."""
    return torch.as_tensor(qp._E7, dtype=like.dtype, device=like.device)


def _passive_solve(ET: torch.Tensor, idx: torch.Tensor, used: torch.Tensor, f: torch.Tensor):
    """z (B, 7) = argmin ||C z - f|| over the passive columns C = ET[b, idx[b, :k]] (zero in the
    unused slots), and whether the factorisation held (B,)."""
    C = torch.gather(ET, 1, idx.unsqueeze(-1).expand(-1, -1, 7)) * used.unsqueeze(-1)  # (B, 7 slots, 7)
    G = C @ C.transpose(1, 2) + torch.diag_embed((~used).to(C.dtype))
    L, info = torch.linalg.cholesky_ex(G)
    rhs = C @ f.unsqueeze(-1)  # (B, 7, 1); zero in unused slots
    z = torch.cholesky_solve(rhs, L).squeeze(-1) * used
    return z, info == 0


def lawson_hanson(ET: torch.Tensor, valid: torch.Tensor, tol: float = qp._ENTER_TOL):
    """Batched Lawson-Hanson for min ||E_b u - e_7||, u >= 0, with E_b = ET[b].T (7, N).

    Args:
        ET: (B, N, 7) float64, the LDP matrices transposed (rows of padding: anything, masked).
        valid: (B, N) bool, the real columns.
    Returns:
        u (B, N) (zero outside ``valid``) and ok (B,): stopped at an optimum by its own test.
    """
    B, N, _ = ET.shape
    dev, dt = ET.device, ET.dtype
    # one dummy column N (zero, never valid) that the unused slots point at, so that a scatter
    # over the slots never writes one column twice
    ET = torch.cat([ET * valid.unsqueeze(-1), torch.zeros(B, 1, 7, dtype=dt, device=dev)], dim=1)
    valid = torch.cat([valid, torch.zeros(B, 1, dtype=torch.bool, device=dev)], dim=1)
    f = _e7(ET).expand(B, 7)
    rows = torch.arange(B, device=dev)
    u = torch.zeros(B, N + 1, dtype=dt, device=dev)
    passive = torch.zeros(B, N + 1, dtype=torch.bool, device=dev)
    idx = torch.full((B, _SLOTS), N, dtype=torch.long, device=dev)
    k = torch.zeros(B, dtype=torch.long, device=dev)
    slot = torch.arange(_SLOTS, device=dev)
    running = valid.any(1)
    ok = ~running
    outer = inner_steps = 0
    for outer in range(3 * N + 30):  # noqa: B007  (counted in STATS)
        r = f - torch.einsum("bn,bnm->bm", u, ET)
        w = torch.einsum("bnm,bm->bn", ET, r).masked_fill(passive | ~valid, -torch.inf)
        best_w, best = w.max(1)
        done = running & ((best_w <= tol) | (k == _SLOTS))
        ok |= done
        running &= ~done
        if not bool(running.any()):
            break
        # the entering column joins the passive set of every running problem
        idx[rows[running], k[running]] = best[running]
        passive[rows[running], best[running]] = True
        k = k + running.long()
        inner = running.clone()
        for _ in range(_INNER_STEPS):
            inner_steps += 1
            used = slot < k.unsqueeze(1)
            z, factored = _passive_solve(ET, idx, used, f)
            broke = inner & ~factored
            running &= ~broke
            inner &= ~broke
            u_slot = torch.gather(u, 1, idx)
            neg = used & (z <= 0.0)
            feasible = inner & ~neg.any(1)
            # feasible: the least squares is the new iterate
            u.scatter_(1, idx, torch.where((feasible.unsqueeze(1) & used), z, u_slot))
            inner &= ~feasible
            if not bool(inner.any()):
                break
            # infeasible: step back along u -> z to the first column that reaches zero, drop it
            u_slot = torch.gather(u, 1, idx)  # with the feasible problems' new iterates
            gap = u_slot - z
            ratio = torch.where(neg, torch.where(gap > 0.0, u_slot / gap.clamp_min(1e-300), 0.0), 1.0)
            alpha = ratio.min(1).values.clamp(max=1.0).unsqueeze(1)
            stepped = u_slot + alpha * (z - u_slot)
            move = inner.unsqueeze(1) & used
            new_slot = torch.where(move, stepped, u_slot)
            keep = used & ~(move & (new_slot <= 1e-15))
            dropped = used & ~keep
            u.scatter_(1, idx, torch.where(move, torch.where(keep, new_slot, 0.0), u_slot))
            passive[rows.unsqueeze(1).expand(-1, _SLOTS)[dropped], idx[dropped]] = False
            # compact the kept slots to the front (stable), as the compiled loop does
            order = torch.argsort((~keep).to(torch.int8), dim=1, stable=True)
            k = keep.sum(1)
            idx = torch.gather(idx, 1, order).masked_fill(slot >= k.unsqueeze(1), N)
            inner &= k > 0
        running &= ~inner  # an inner loop that did not settle: the host solves it
    STATS["last_outer_steps"], STATS["last_inner_steps"] = outer + 1, inner_steps
    return u[:, :N], ok & ~running


def solve_padded(J: torch.Tensor, b: torch.Tensor, q: torch.Tensor, valid: torch.Tensor):
    """Problems on one device, padded: J (B, 6, N), b (B, 6), q (B, N), valid (B, N).

    Returns (lambdas (B, N), residual (B, 6), energy (B,), e_rel (B,), certified (B,)): the
    optimum of every problem whose KKT certificate holds; ``certified`` False marks the others
    (rare: rank-deficient passive sets), whose outputs are to be replaced by the host solver's.
    """
    dt = torch.float64
    J, b, q = J.to(dt), b.to(dt), q.to(dt)
    scale = torch.linalg.vector_norm(b, dim=1)
    tiny = scale <= qp._TINY
    inv = torch.where(tiny, torch.ones_like(scale), 1.0 / scale)
    h = torch.einsum("bmn,bm->bn", J, b)
    ET = torch.cat([-J.transpose(1, 2), ((h - 0.5 * q) * inv.unsqueeze(1)).unsqueeze(-1)], dim=2)
    ET = ET * valid.unsqueeze(-1)
    live = valid & ~tiny.unsqueeze(1)
    u, ok = lawson_hanson(ET, live)
    # the compiled solver's certificate: w = E^T (e_7 - E u) <= tol, |w| <= tol where u > 0
    r = _e7(ET) - torch.einsum("bn,bnm->bm", u, ET)
    w = torch.einsum("bnm,bm->bn", ET, r)
    bad = live & ((w > qp._KKT_TOL) | (u < 0.0) | ((u > 0.0) & (w.abs() > qp._KKT_TOL)))
    certified = ok & ~bad.any(1)
    hu = (ET[..., 6] * u).sum(1)
    factor = torch.where(tiny, torch.zeros_like(scale), scale / (1.0 - hu))
    lam = u * factor.unsqueeze(1)
    residual = b - torch.einsum("bmn,bn->bm", J, lam)
    e_rel = (q * lam).sum(1)
    energy = e_rel + (residual * residual).sum(1)
    return lam, residual, energy, e_rel, certified


def solve_many(J, b, q, counts, device: str | torch.device = "cpu") -> qp.BatchQPSolution:
    """``hoic.sim.qp.solve_many`` (same arguments, same flat layout, same result) on ``device``;
    problems whose certificate fails are solved again by the host solver."""
    J = np.asarray(J, float)
    b = np.asarray(b, float)
    counts = np.asarray(counts, np.int64)
    q = np.zeros(J.shape[1]) if q is None else np.asarray(q, float)
    N = max(int(counts.max(initial=0)), 1)
    starts = np.cumsum(counts) - counts
    col = np.arange(N)
    valid = col[None, :] < counts[:, None]
    src = np.where(valid, starts[:, None] + col[None, :], 0)
    Jp = np.where(valid[:, None, :], J[:, src].transpose(1, 0, 2), 0.0)
    qp_ = np.where(valid, q[src], 0.0)
    t = lambda a: torch.as_tensor(a, device=device)  # noqa: E731
    lam, res, energy, e_rel, cert = (x.cpu().numpy() for x in solve_padded(t(Jp), t(b), t(qp_), t(valid)))
    lam_flat = lam[valid]
    failed = np.flatnonzero(~cert & (counts > 0))
    STATS["device"] += int(np.count_nonzero(counts > 0)) - len(failed)
    STATS["host_fallback"] += len(failed)
    if len(failed):
        sub = qp.solve_many(
            np.concatenate([J[:, starts[i] : starts[i] + counts[i]] for i in failed], axis=1),
            b[failed],
            np.concatenate([q[starts[i] : starts[i] + counts[i]] for i in failed]),
            counts[failed],
        )
        res[failed], energy[failed], e_rel[failed] = sub.residual, sub.energy, sub.e_rel
        sub_stops = np.cumsum(counts[failed])
        for j, i in enumerate(failed):
            lam_flat[starts[i] : starts[i] + counts[i]] = sub.lambdas[sub_stops[j] - counts[i] : sub_stops[j]]
    return qp.BatchQPSolution(lam_flat, res, energy, e_rel)
