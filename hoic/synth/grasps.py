"""Grasps: what a grasp planner hands the IK (``Template``: surface targets and a starting hand
frame), what the IK gives back (``Grasp``: the pose at first contact, an opened pre-shape and the
approach direction), and the solve between them (``best_of``).

Templates come from the planner of ``mesh_grasps.py`` (antipodal pad pairs on the object's mesh),
for the demo shapes and a user's mesh alike, oriented for a right hand that reaches from the
person's side of the table (world -y, the camera faces the person from +y). The fingers are then
closed in simulation until they touch (``programs.close``).

Demo object frames (``hoic.synth.objects``; the bounding-box centre is the origin) and their rest
orientations (``REST_ROTATION``):
  box    x 39, y 61, z 106 mm, rests upright (z up);
  bottle revolved about z, rests upright;
  banana long axis z, bend towards +y, 41 mm thick along x; rests on its side (x up).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hoic.geometry import mat_to_rotvec
from hoic.synth.grasp_ik import GraspIK, GraspTargets

# Relaxed finger angles (abd, flex, pip, dip) x 5: the IK's resting preference.
RELAXED = np.array([0.0, 0.35, 0.35, 0.2] * 4 + [0.3, 0.3, 0.2, 0.2])
MAX_ROOT_ANGLE = 2.6  # rad: keep grasps clear of the ball joint's limit (3.0) in hand.xml


@dataclass(frozen=True)
class Template:
    """Targets + the hand frame the IK starts from (object frame): approach = palm outward
    normal direction the hand comes from; forward = the fingers' direction."""

    name: str
    kind: str  # "power" | "precision"
    targets: GraspTargets
    approach: np.ndarray
    forward: np.ndarray
    fingers: tuple[int, ...]  # fingers that close


@dataclass(frozen=True)
class Grasp:
    """A solved grasp in the object frame."""

    name: str
    kind: str
    pose: np.ndarray  # (26,) pads `clearance` off their contacts
    preshape: np.ndarray  # (26,) same root, fingers opened
    approach: np.ndarray  # (3,) unit, object frame
    fingers: tuple[int, ...]
    error: float  # m, IK placement error
    press: np.ndarray  # (5, 4) joint direction per finger moving its pad 1 m into the object


# Resting orientation on the table: world-from-object rotation (columns = object axes in world).
REST_ROTATION = {
    "box": np.eye(3),
    "bottle": np.eye(3),
    "banana": np.array([[0.0, 0, -1], [0, 1, 0], [1, 0, 0]]),  # x_obj -> up, z_obj -> -x world
}


# --------------------------------------------------------------------------------------- solve
def _initial_guesses(t: Template, rng: np.random.Generator, n: int) -> list[np.ndarray]:
    """Hand poses (object frame) with the palm facing the object from ``approach``, fingers
    along ``forward``, a few centimetres out, with small random turns."""
    out = []
    for i in range(n):
        z = t.approach
        y = t.forward - np.dot(t.forward, z) * z
        y /= np.linalg.norm(y)
        jitter = 0.0 if i == 0 else rng.normal(0, 0.25)
        y = np.cos(jitter) * y + np.sin(jitter) * np.cross(z, y)
        x = np.cross(y, z)
        R = np.stack([x, y, z], axis=1)
        centre = np.mean([c.point for c in t.targets.pads.values()], axis=0)
        q = np.zeros(26)
        q[3:6] = mat_to_rotvec(R)
        q[:3] = centre + z * 0.06 - y * 0.05
        q[6:] = RELAXED
        out.append(q)
    return out


def best_of(
    ik: GraspIK,
    draw,
    rng: np.random.Generator,
    clearance: float = 0.004,
    tries: int = 3,
    open_m: float = 0.025,
) -> Grasp | None:
    """Solve up to ``tries`` templates from ``draw()`` (a ``Template``, or None: no more) and keep
    the best; stops early at a close fit. None if the first draw gives nothing."""
    best = None
    for _ in range(tries):
        t = draw()
        if t is None:
            return best
        pose, err = ik.solve(t.targets, _initial_guesses(t, rng, 2), clearance=clearance, max_nfev=40)
        if np.linalg.norm(pose[3:6]) > MAX_ROOT_ANGLE:
            err += 1.0
        if best is None or err < best.error:
            press = ik.press_directions(pose, t.targets)
            # pre-shape: every pad backed off its contact along its own press direction, so the
            # hand's shape is kept and only the aperture widens (extended fingers would land on
            # the object while the hand moves in)
            pre = pose.copy()
            pre[6:] = np.clip(pose[6:] - open_m * press.ravel(), ik.ranges[6:, 0], ik.ranges[6:, 1])
            best = Grasp(t.name, t.kind, pose, pre, t.approach, t.fingers, err, press)
        if err < 0.012:
            break
    return best
