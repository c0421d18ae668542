"""Grasps of a mesh-file object (a ``synth.objects`` entry without a procedural shape): the
templates of ``grasps.py`` built from the antipodal pad pairs of ``grasp_planner.py``, and the
object's resting orientation on the table.

The pairs are found on the mesh as it lies now (its rotation in the world, the table below it),
so that the approach comes from above whatever stable pose the object rests in. One of the best
pairs that suit the reach (a closing line along the person's forward direction: fingers on the far
side, thumb on the near side) becomes a ``grasps.Template``:

  precision: the thumb pad on the near contact, index and middle on the far one, side by side
             along the pair's tangent (the grip line's perpendicular in the hand's plane);
  power:     the thumb on the near side, the four finger pads spread along the far side in the
             tangent's direction; the palm hovers over them and presses in once the fingers have
             closed (``programs.close``), as the banana's top grasp does. A palm target on the
             surface above the grip left the IK 22-48 mm off (median over draws: sphere 23, lying
             cylinder 22, L-block 48 across its 30 mm bar, the mug 65 with the cup's floor seen
             through its opening) against 6-15 mm without it.

``plan_grasp`` solves the IK for the template as ``grasps.plan_grasp`` does; the caller
(``programs.plan``) rehearses it and skips what fails. The demo shapes come here with
``synth.motion.grasps: planner`` (their default is their templates).
"""

from __future__ import annotations

import numpy as np
import trimesh

from hoic.synth import grasp_planner
from hoic.synth.grasp_ik import GraspIK, GraspTargets
from hoic.synth.grasps import RELAXED, Grasp, Template, _unit, best_of

WIDTH_M = {"precision": (0.02, 0.085), "power": (0.03, 0.105)}  # thumb-index pinch is narrower
TOP_PAIRS = 20  # a candidate is drawn from this many of the best-suited pairs
UPRIGHT_DEG = 10.0  # a stable pose this close to the mesh's own z-up keeps the mesh's orientation


def rest_rotation(mesh: trimesh.Trimesh) -> np.ndarray:
    """World-from-object rotation of a stable resting orientation (``trimesh`` stable poses of the
    convex hull from the centre of mass). The mesh's own orientation (z up) is kept when it is one
    of them: the file's author chose it (a cylinder modelled lying stays lying, though standing on
    an end is the single most probable pose); otherwise the most probable pose."""
    transforms, prob = trimesh.poses.compute_stable_poses(mesh)
    ups = np.array([T[:3, :3].T @ [0.0, 0, 1] for T in transforms])  # object axis turned up
    own = np.flatnonzero(ups[:, 2] > np.cos(np.radians(UPRIGHT_DEG)))
    i = int(own[np.argmax(prob[own])]) if len(own) else int(np.argmax(prob))
    return np.asarray(transforms[i][:3, :3], float)


class MeshGrasps:
    """Antipodal pairs of one object mesh (object frame, metres) and templates made from them."""

    def __init__(self, mesh: trimesh.Trimesh, samples: int = 2000):
        self.mesh = mesh
        self.samples = samples

    def pairs(self, R: np.ndarray, height: float) -> dict[str, np.ndarray]:
        """The pairs of the object turned by world-from-object ``R`` with its origin ``height``
        above the table, best first; points and directions back in the object frame."""
        turned = trimesh.Trimesh(np.asarray(self.mesh.vertices) @ R.T, self.mesh.faces, process=False)
        g = grasp_planner.antipodal_pairs(turned, samples=self.samples, table_z=-height, seed=0)
        return {k: (v @ R if v.ndim == 2 else v) for k, v in g.items()}  # rows R^T v

    def template(
        self,
        ik: GraspIK,
        kind: str,
        pairs: dict[str, np.ndarray],
        fwd: np.ndarray,
        up: np.ndarray,
        rng: np.random.Generator,
        view: np.ndarray | None = None,
    ) -> Template | None:
        """A template of ``kind`` on one pair drawn from the best that suit the forward direction
        ``fwd`` (object frame; ``up`` the world's up in it). None when no pair fits the span.

        ``view`` (object frame, towards the camera; ``motion.grasp_view: across``): the pairs whose
        closing line runs across the view are preferred instead of those along the reach, which
        towards a camera facing the person put the fingers on the face the camera sees."""
        lo, hi = WIDTH_M[kind]
        ok = np.flatnonzero((pairs["width"] >= lo) & (pairs["width"] <= hi))
        if not len(ok):
            return None
        d_h, f_h = _horizontal(pairs["axis"][ok], up), _horizontal(fwd, up)
        if view is None:
            # a closing line along the reach keeps the wrist straight; one sideways needs a turned hand
            score = pairs["quality"][ok] * (0.3 + 0.7 * np.abs(d_h @ f_h))
        else:
            score = pairs["quality"][ok] * (0.3 + 0.7 * (1.0 - np.abs(d_h @ _horizontal(view, up))))
        top = ok[np.argsort(-score, kind="stable")[:TOP_PAIRS]]
        i = int(top[rng.integers(len(top))])
        axis = pairs["axis"][i]
        f = axis if np.dot(axis, f_h) >= 0 else -axis  # towards the far contact: the fingers' side
        a = -pairs["approach"][i]  # the hand comes from here (the planner's is the direction it moves)
        xh = _unit(np.cross(f, a))  # the hand's x axis, index -> little: the pair's tangent
        c = pairs["midpoint"][i]
        if kind == "precision":
            pads = {
                0: _surface(ik, c, -xh * 0.010, f),
                1: _surface(ik, c - a * 0.004, xh * 0.010, f),
                4: ik.surface(c - a * 0.002, -f),
            }
            tg = GraspTargets(pads, None, xh, RELAXED)
            return Template("mesh_pinch", "precision", tg, _unit(a - 0.4 * f), f, (0, 1, 4))
        # the fingers' spread shrinks on an object narrower than a hand along the tangent
        span = (np.asarray(self.mesh.vertices) - c) @ xh
        s = min(1.0, 0.8 * min(-span.min(), span.max()) / 0.026)
        pads = {
            k: _surface(ik, c, xh * off * s, f - 0.2 * a)
            for k, off in enumerate((-0.026, -0.008, 0.01, 0.026))
        }
        pads[4] = _surface(ik, c, -xh * 0.012 * s, -f - 0.2 * a)
        tg = GraspTargets(pads, None, xh, RELAXED)  # the palm hovers (see the module's text)
        return Template("mesh_wrap", "power", tg, a, f, (0, 1, 2, 3, 4))


def _horizontal(v: np.ndarray, up: np.ndarray) -> np.ndarray:
    """Unit direction(s) of ``v`` (..., 3) in the plane normal to ``up``, the table's plane."""
    h = v - (v @ up)[..., None] * up
    return h / np.maximum(np.linalg.norm(h, axis=-1, keepdims=True), 1e-9)


def _surface(ik: GraspIK, centre: np.ndarray, offset: np.ndarray, direction: np.ndarray):
    """``ik.surface`` at ``centre + offset``; an offset past the object's edge is halved, then
    dropped (the grip line itself always meets the surface)."""
    for shrink in (1.0, 0.5):
        try:
            return ik.surface(centre + shrink * offset, direction)
        except ValueError:
            continue
    return ik.surface(centre, direction)


def plan_grasp(
    ik: GraspIK,
    planner: MeshGrasps,
    kind: str,
    R: np.ndarray,
    height: float,
    forward_obj: np.ndarray,
    rng: np.random.Generator,
    clearance: float = 0.004,
    tries: int = 3,
    open_m: float = 0.025,
    view_obj: np.ndarray | None = None,
) -> Grasp | None:
    """``grasps.plan_grasp`` for a mesh object resting with rotation ``R``, origin ``height`` above
    the table: the best of ``tries`` templates drawn from its pairs; None if it has no pair.
    ``view_obj``: the direction to the camera (object frame), see ``MeshGrasps.template``."""
    pairs = planner.pairs(R, height)
    up = R.T @ np.array([0.0, 0, 1])
    draw = lambda: planner.template(ik, kind, pairs, forward_obj, up, rng, view_obj)  # noqa: E731
    return best_of(ik, draw, rng, clearance, tries, open_m)
