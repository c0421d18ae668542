"""Grasp templates for the demo objects (box, bottle, banana): power and precision grasps.

A template turns random parameters into surface targets in the object frame (``GraspTargets``:
where the finger pads and the palm go), oriented for a right hand that reaches from the person's
side of the table (world -y, the camera faces the person from +y). ``plan_grasp`` solves the IK
(``grasp_ik.py``) and returns a ``Grasp``: the pose at first contact, an opened pre-shape and the
approach direction; the fingers are then closed in simulation until they touch (``take.py``).

Object frames (``hoic.synth.objects``; the bounding-box centre is the origin):
  box    x 39, y 61, z 106 mm, rests upright (z up);
  bottle revolved about z, rests upright;
  banana long axis z, bend towards +y, 41 mm thick along x; rests on its side (x up).

Templates:
  power:     box_side (palm on the narrow face, fingers round one broad face, thumb on the other),
             bottle_wrap (palm on the side, fingers and thumb around the body),
             banana_top (palm on top of the middle, fingers round the far side, thumb the near).
  precision: box_pinch, bottle_pinch (thumb against index + middle across the body),
             banana_pinch (thumb against index + middle across the middle).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hoic.geometry import mat_to_rotvec
from hoic.synth.grasp_ik import GraspIK, GraspTargets

# Relaxed finger angles (abd, flex, pip, dip) x 5: the IK's resting preference.
RELAXED = np.array([0.0, 0.35, 0.35, 0.2] * 4 + [0.3, 0.3, 0.2, 0.2])
MAX_ROOT_ANGLE = 2.6  # rad: keep grasps clear of the ball joint's limit (3.0) in hand.xml


def _horizontal(v: np.ndarray) -> np.ndarray:
    v = np.array(v, float)
    v[2] = 0.0
    return v / np.linalg.norm(v)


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


# ------------------------------------------------------------------------------------ templates
# Each template: (ik, extents m (3,), forward direction in the object frame, rng) -> Template.
# Hand axes for a right hand: y = fingers, z = back of the hand, x = y cross z (index -> little).
def _unit(v) -> np.ndarray:
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)


def box_side(ik: GraspIK, ext: np.ndarray, fwd: np.ndarray, rng: np.random.Generator) -> Template:
    """Palm on the narrow face towards the person, index on top; the fingers wrap onto one broad
    face, the thumb lies along the other (the grip of a juice box taken from the side)."""
    up = np.array([0.0, 0, 1])
    n = np.array([0, -1.0 if fwd[1] >= 0 else 1.0, 0])  # the narrow (y) face the hand comes from
    xh = -up
    yh = np.cross(n, xh)  # fingers point across the narrow face, then curl over the broad one
    hy = ext[1] / 2
    z0 = rng.uniform(-0.015, 0.01)
    back = rng.uniform(0.018, 0.03)  # how far along the broad faces the pads sit from the palm
    pads = {
        k: ik.surface(up * (z0 + dz) + n * (hy - back - dy), yh)
        for k, (dz, dy) in enumerate(((0.027, 0.0), (0.009, 0.004), (-0.009, 0.004), (-0.026, 0.0)))
    }
    pads[4] = ik.surface(up * (z0 + 0.02) + n * (hy - back - 0.005), -yh)
    palm = ik.surface(up * z0, n)
    tg = GraspTargets(pads, palm, xh, RELAXED)
    return Template("box_side", "power", tg, n, yh, (0, 1, 2, 3, 4))


def box_pinch(ik: GraspIK, ext: np.ndarray, fwd: np.ndarray, rng: np.random.Generator) -> Template:
    """Thumb against index + middle across the thin (x) dimension, from above, the grip line
    near the height of the centre of mass (a grip far above it lets the box swing)."""
    up = np.array([0.0, 0, 1])
    f = np.array([1.0 if fwd[0] >= 0 else -1.0, 0, 0])
    xh = np.cross(f, up)
    z0 = rng.uniform(-0.005, 0.02)
    y0 = rng.uniform(-0.01, 0.01)
    pads = {
        0: ik.surface(xh * (y0 - 0.010) + up * z0, f),
        1: ik.surface(xh * (y0 + 0.010) + up * (z0 - 0.004), f),
        4: ik.surface(xh * y0 + up * (z0 - 0.002), -f),
    }
    tg = GraspTargets(pads, None, xh, RELAXED)
    return Template("box_pinch", "precision", tg, _unit(up - 0.4 * f), f, (0, 1, 4))


def bottle_wrap(ik: GraspIK, ext: np.ndarray, fwd: np.ndarray, rng: np.random.Generator) -> Template:
    """Palm against the body from the person's side, index on top; fingers curl round one
    side, the thumb round the other."""
    up = np.array([0.0, 0, 1])
    fwd = _horizontal(fwd)
    a = -fwd  # the hand comes from the person's side
    side = np.cross(fwd, up)  # where the fingers point before curling
    z0 = -ext[2] / 2 + ext[2] * rng.uniform(0.28, 0.42)
    c = up * z0
    ang = lambda phi: np.cos(phi) * a + np.sin(phi) * side  # noqa: E731
    pads = {
        k: ik.surface(c + up * dz, ang(phi))
        for k, (phi, dz) in enumerate(((1.9, 0.028), (2.15, 0.009), (2.3, -0.01), (2.4, -0.027)))
    }
    pads[4] = ik.surface(c + up * 0.03, ang(-1.6))
    palm = ik.surface(c, a)
    tg = GraspTargets(pads, palm, -up, RELAXED)
    return Template("bottle_wrap", "power", tg, a, side, (0, 1, 2, 3, 4))


def bottle_pinch(ik: GraspIK, ext: np.ndarray, fwd: np.ndarray, rng: np.random.Generator) -> Template:
    """Precision grip across the body from above-behind: thumb on the near side, index and
    middle on the far side, just above the centre of mass."""
    up = np.array([0.0, 0, 1])
    fwd = _horizontal(fwd)
    xh = np.cross(fwd, up)
    c = up * rng.uniform(-0.005, 0.015)
    d = lambda phi: np.cos(phi) * fwd + np.sin(phi) * xh  # noqa: E731
    pads = {0: ik.surface(c, d(-0.3)), 1: ik.surface(c + up * -0.006, d(0.3)), 4: ik.surface(c, -fwd)}
    tg = GraspTargets(pads, None, xh, RELAXED)
    return Template("bottle_pinch", "precision", tg, _unit(up - 0.5 * fwd), fwd, (0, 1, 4))


def _banana_frame(
    ik: GraspIK, fwd: np.ndarray, rng: np.random.Generator, spread: float, at_com: bool = False
):
    """Resting on its side: object x is up. Centre of the tube's middle section, 'across' the
    tube pointing forward, and the hand x axis along the tube."""
    up = np.array([1.0, 0, 0])
    across = np.array([0, 1.0 if fwd[1] >= 0 else -1.0, 0])
    xh = np.cross(across, up)
    z = rng.uniform(-spread, spread) + (ik.centre_of_mass[2] if at_com else 0.0)
    lo, hi = ik.surface([0, 0, z], [0, -1.0, 0]), ik.surface([0, 0, z], [0, 1.0, 0])
    centre = 0.5 * (lo.point + hi.point)
    return up, across, xh, centre


def banana_top(ik: GraspIK, ext: np.ndarray, fwd: np.ndarray, rng: np.random.Generator) -> Template:
    """Hand over the middle: four fingers on the far edge, the thumb on the near edge (across the
    70 mm), the palm above, pressing down once the fingers have closed."""
    up, across, xh, c = _banana_frame(ik, fwd, rng, 0.012)
    pads = {
        k: ik.surface(c + xh * off, across - 0.2 * up) for k, off in enumerate((-0.026, -0.008, 0.01, 0.026))
    }
    pads[4] = ik.surface(c - xh * 0.012, -across - 0.2 * up)
    tg = GraspTargets(pads, None, xh, RELAXED)  # the palm hovers; it presses down once closed
    return Template("banana_top", "power", tg, up, across, (0, 1, 2, 3, 4))


def banana_pinch(ik: GraspIK, ext: np.ndarray, fwd: np.ndarray, rng: np.random.Generator) -> Template:
    """Thumb against index + middle across the tube at its centre of mass (two pads cannot stop
    a 19 cm object pivoting about a grip line that misses it), from above."""
    up, across, xh, c = _banana_frame(ik, fwd, rng, 0.003, at_com=True)
    pads = {
        0: ik.surface(c - xh * 0.010, across),
        1: ik.surface(c + xh * 0.010, across),
        4: ik.surface(c, -across),
    }
    tg = GraspTargets(pads, None, xh, RELAXED)
    return Template("banana_pinch", "precision", tg, _unit(up - 0.3 * across), across, (0, 1, 4))


TEMPLATES = {
    "box": {"power": box_side, "precision": box_pinch},
    "bottle": {"power": bottle_wrap, "precision": bottle_pinch},
    "banana": {"power": banana_top, "precision": banana_pinch},
}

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


def plan_grasp(
    ik: GraspIK,
    shape: str,
    kind: str,
    ext_m: np.ndarray,
    forward_obj: np.ndarray,
    rng: np.random.Generator,
    clearance: float = 0.004,
    tries: int = 3,
    open_m: float = 0.025,
) -> Grasp:
    """Sample a template of ``kind`` for ``shape`` and solve it; the best of ``tries`` samples."""
    draw = TEMPLATES[shape][kind]
    return best_of(ik, lambda: draw(ik, ext_m, forward_obj, rng), rng, clearance, tries, open_m)
