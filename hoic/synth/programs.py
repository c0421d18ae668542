"""Scripted manipulation programs with randomised parameters: approach, power and precision
grasps, lift, rotate, translate, shake, place, release, re-grasp.

Each primitive is a generator over video frames (see ``take.py``): it yields the hand's target
trajectory for the next frame and may look at the simulated state in between (closing the
fingers until they touch, placing the object back on the table). ``capture_program`` strings
primitives together for the capture's duration:

    protocol: hold_open (~1 s: open hand, palm to the camera, fingers up)
    cycle, repeated while time is left (a later cycle re-grasps, power and precision alternate):
        approach (reach to a stand-off, then in along the approach direction)
        close (fingers move until contact, then squeeze with a grip force for the object's weight)
        lift, 2-4 of {rotate, translate, shake, pause}, place, release
    rest

The driver (``generate.simulate_take``) runs each cycle from a snapshot of the take: a cycle that
breaks a rejection rule is rewound and regenerated with the next random sub-stream.

Moves are minimum-jerk at human speeds (``motion.py``). Randomness comes only from ``ctx.rng``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from hoic.camera import project
from hoic.geometry import mat_to_rotvec, quat_to_mat, rotvec_to_mat
from hoic.hand import joint_ranges
from hoic.synth import grasps as grasp_mod
from hoic.synth import mesh_grasps
from hoic.synth.grasp_ik import GraspIK
from hoic.synth.motion import Move, duration_for, rotation_angle
from hoic.synth.render import object_visible_fraction
from hoic.synth.take import Hold, Rejected, Take

# Open hand of the protocol: fingers extended, slightly spread, thumb a little abducted.
OPEN_HAND = np.array(
    [
        0.15,
        0.05,
        0.05,
        0.03,
        0.0,
        0.05,
        0.05,
        0.03,
        -0.1,
        0.05,
        0.05,
        0.03,
        -0.25,
        0.05,
        0.05,
        0.03,
        0.25,
        0.1,
        0.05,
        0.05,
    ]
)
CURLED = np.array([0.0, 1.0, 1.1, 0.6])  # a finger that takes no part in a precision grasp


@dataclass
class Context:
    """Everything a program needs: the take, the grasp IK, the object, speeds, the seed."""

    take: Take
    ik: GraspIK
    shape: str | None  # None: a mesh-file object, grasped by ``mesh_grasps``
    extents: np.ndarray  # m
    rest_rotation: np.ndarray  # world-from-object rotation of the resting object (yaw 0)
    mass: float
    rng: np.random.Generator
    cfg: dict  # the synth section's 'motion' settings
    log: list = field(default_factory=list)  # executed primitives for labels/synth.json
    mesh_grasps: mesh_grasps.MeshGrasps | None = None  # the planner's grasps (a mesh file; motion.grasps)

    def note(self, name: str, **params) -> None:
        self.log.append({"name": name, "t": round(self.take.t, 4), **_jsonable(params)})


def _jsonable(d: dict) -> dict:
    return {k: (np.round(v, 5).tolist() if isinstance(v, np.ndarray) else v) for k, v in d.items()}


# --------------------------------------------------------------------------------- primitives
def move(
    ctx: Context,
    pose: np.ndarray,
    speed: float | None = None,
    rate: float | None = None,
    minimum: float = 0.35,
    arc: np.ndarray | None = None,
):
    """Minimum-jerk move of the target from where it is to ``pose`` (optionally arcing)."""
    c = ctx.cfg
    start = ctx.take.target.copy()
    pose = np.asarray(pose, float).copy()
    pose[6:] = np.clip(pose[6:], _RANGES[6:, 0], _RANGES[6:, 1])
    dur = duration_for(
        float(np.linalg.norm(pose[:3] - start[:3])),
        rotation_angle(start, pose),
        speed or c["reach_speed"],
        rate or c["turn_rate"],
        minimum,
    )
    dur = max(dur, 1.875 * float(np.abs(pose[6:] - start[6:]).max()) / c["finger_rate"])
    mv = Move(ctx.take.t, dur, start, pose, arc=None if arc is None else np.asarray(arc, float))
    while ctx.take.t < mv.t1 - 1e-9:
        yield mv


def hold(ctx: Context, seconds: float):
    h = Hold(ctx.take.target.copy())
    for _ in range(max(1, int(round(seconds * ctx.take.fps)))):
        yield h


def _world_pose(T_obj: np.ndarray, pose_obj: np.ndarray) -> np.ndarray:
    """Hand pose in the object frame -> world."""
    out = pose_obj.copy()
    out[:3] = T_obj[:3, :3] @ pose_obj[:3] + T_obj[:3, 3]
    out[3:6] = mat_to_rotvec(T_obj[:3, :3] @ rotvec_to_mat(pose_obj[3:6]))
    return out


def _about(pose: np.ndarray, R: np.ndarray, centre: np.ndarray, shift: np.ndarray) -> np.ndarray:
    """Hand pose turned by R about ``centre`` and then shifted (world)."""
    out = pose.copy()
    out[:3] = centre + R @ (pose[:3] - centre) + shift
    out[3:6] = mat_to_rotvec(R @ rotvec_to_mat(pose[3:6]))
    return out


def plan(ctx: Context, kind: str) -> tuple[grasp_mod.Grasp, np.ndarray]:
    """A grasp of ``kind`` for the object as it lies now, and the object's pose matrix.

    Up to ``grasp_candidates`` templates are sampled; the first whose IK is close enough and
    whose rehearsal holds (``rehearse``) is taken, as a person picks a grip they know works."""
    take = ctx.take
    T = take.object_matrix()
    R = T[:3, :3]
    ctx.ik.table = np.concatenate([R.T @ np.array([0, 0, 1.0]), [T[2, 3]]])  # height above z = 0
    lo, hi = ctx.cfg["forward_yaw"]
    why = []
    for _ in range(ctx.cfg["grasp_candidates"]):
        yaw = ctx.rng.uniform(lo, hi)
        fwd_world = np.array([-np.sin(yaw), np.cos(yaw), 0.0])  # the person reaches along +y
        if ctx.mesh_grasps is not None:  # templates on the antipodal pairs as it lies now
            view = None
            if ctx.cfg["grasp_view"] == "across":
                view = R.T @ (take.intr.world_from_camera[:3, 3] - T[:3, 3])
            g = mesh_grasps.plan_grasp(
                ctx.ik, ctx.mesh_grasps, kind, R, float(T[2, 3]), R.T @ fwd_world, ctx.rng, view_obj=view
            )
            if g is None:
                why.append(f"no {kind} pad pair within the hand's span")
                continue
        else:
            g = grasp_mod.plan_grasp(ctx.ik, ctx.shape, kind, ctx.extents, R.T @ fwd_world, ctx.rng)
        # power grasps close onto the object wherever the fingers land; precision grasps need
        # their pads where the template put them
        limit = ctx.cfg["max_ik_error"] * (1.0 if kind == "power" else 0.5)
        if g.error > limit:
            why.append(f"{g.name}: IK {g.error * 1e3:.0f} mm off")
            continue
        verdict = rehearse(ctx, g, T)
        if verdict is None:
            return g, T
        why.append(f"{g.name}: {verdict}")
    raise Rejected("grasp_failed", "; ".join(why))


def rehearse(ctx: Context, g: grasp_mod.Grasp, T: np.ndarray) -> str | None:
    """Try a grasp in a copy of the world: the hand placed at the stand-off with its pre-shape,
    moved in, fingers closed, object lifted 5 cm and jerked up 3 cm. None if it held (and, with
    ``min_visible`` > 0, left at least that share of the object's silhouette in the camera's view:
    the planner's grasps from above put the fingers on the face the camera sees), else the reason
    it failed."""
    main = ctx.take
    t = Take(main.scene, main.intr, main.fps, main.substeps, main.max_penetration, view_margin_px=-1e9)
    t.set_object_vertices(main._vertices)
    start, pre = pre_grasp(ctx, g, T)
    t.reset(start, main.object_pose())
    sub = Context(
        t, ctx.ik, ctx.shape, ctx.extents, ctx.rest_rotation, ctx.mass, np.random.default_rng(0), ctx.cfg
    )

    def program():
        yield from move(sub, pre, speed=ctx.cfg["fine_speed"], minimum=0.3)
        yield from settle(sub, T)
        yield from close(sub, g, T)
        yield from lift(sub, 0.05)
        up = t.target.copy()
        up[2] += 0.03
        yield from move(sub, up, speed=0.6, minimum=0.2)
        yield from hold(sub, 0.2)

    try:
        t.run(program(), int(8 * main.fps), until_done=True)
    except Rejected as e:
        return str(e)
    if ctx.cfg["min_visible"] > 0:
        visible = object_visible_fraction(t.scene, t.d)
        if visible < ctx.cfg["min_visible"]:
            return f"hides the object: {visible:.0%} of it in view"
    return None


def settle(ctx: Context, T: np.ndarray, seconds: float = 0.12):
    """A short pause at the pre-grasp (the PD catches up); the object must not have been
    pushed out of place on the way in."""
    yield from hold(ctx, seconds)
    moved = float(np.linalg.norm(ctx.take.object_matrix()[:3, 3] - T[:3, 3]))
    if moved > 0.006:
        raise Rejected("grasp_failed", f"the hand pushed the object {moved * 1e3:.0f} mm on its way in")


def pre_grasp(ctx: Context, g: grasp_mod.Grasp, T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(stand-off pose, pre-shape pose) in world. The stand-off lies along the approach
    direction, ``approach_mm`` out or farther: as far as it takes the pre-shaped hand (whose
    fingers may reach round the object) to clear the object by 1 cm."""
    pre = _world_pose(T, g.preshape)
    for d in np.arange(ctx.cfg["approach_mm"] * 1e-3, 0.16, 0.01):
        far = pre.copy()
        far[:3] += T[:3, :3] @ g.approach * d
        f = ctx.ik.features(_object_frame_poses(T, far[None]))
        probes = f["probes"].reshape(-1, 3)
        clear = float(
            (ctx.ik.sdf(probes) - np.repeat(f["probe_radius"], len(probes) // len(f["probe_radius"]))).min()
        )
        if clear > 0.01:
            break
    import os

    if os.environ.get("ARCDBG"):
        sd = ctx.ik.sdf(probes) - np.repeat(f["probe_radius"], len(probes) // len(f["probe_radius"]))
        print(
            "PREGRASP d",
            round(float(d), 3),
            "clear",
            round(clear * 1e3, 1),
            "worst probe",
            int(np.argmin(sd)),
            "approach",
            np.round(g.approach, 2),
        )
    return far, pre


def _object_frame_poses(T: np.ndarray, poses: np.ndarray) -> np.ndarray:
    """World hand poses (K, 26) -> object frame."""
    out = poses.copy()
    out[:, :3] = (poses[:, :3] - T[:3, 3]) @ T[:3, :3]
    out[:, 3:6] = mat_to_rotvec(T[:3, :3].T @ rotvec_to_mat(poses[:, 3:6]))
    return out


def plan_arc(
    ctx: Context, start: np.ndarray, end: np.ndarray, T: np.ndarray, margin: float = 0.015
) -> np.ndarray:
    """The lowest arc (over, then round the sides) along which the hand's capsules stay
    ``margin`` clear of the object and the table and the fingertips stay in view."""
    take = ctx.take
    s = np.linspace(0.0, 1.0, 40)
    h = ctx.cfg["arc_height"]
    away = start[:3] - T[:3, 3]
    away[2] = 0.0
    away = away / max(float(np.linalg.norm(away)), 1e-9)  # horizontally away from the object
    up = np.array([0.0, 0, 1])
    candidates = [
        up * 0.5 * h,
        up * h,
        away * 0.06 + up * 0.5 * h,
        away * 0.1 + up * h,
        np.array([0, 0.08, 0]) + up * 0.5 * h,
        np.array([0, -0.08, 0]) + up * 0.5 * h,
        up * 2 * h,
        np.zeros(3),
    ]

    from hoic.synth.motion import Move

    best, best_clear = candidates[0], -np.inf
    for arc in candidates:
        poses = Move(0.0, 1.0, start, end, arc=arc).at(s)
        f = ctx.ik.features(_object_frame_poses(T, poses))
        probes = f["probes"].reshape(len(s), -1, 3)
        rad = np.repeat(f["probe_radius"], probes.shape[1] // len(f["probe_radius"]))
        sd = (ctx.ik.sdf(probes) - rad[None]).min(axis=1)
        # the ends may be close to the object (just released it, about to grasp it): judge the
        # path by how much closer than its ends it comes
        clear = float(sd[3:-3].min() - min(0.0, sd[0] - margin, sd[-1] - margin))
        tips = np.concatenate([take.kin_tips(poses), poses[:, None, :3]], axis=1)  # fingertips + palm
        uv = project(tips.reshape(-1, 3), take.intr)
        m = 25
        inside = np.all(
            (uv[:, 0] > m)
            & (uv[:, 0] < take.intr.width - m)
            & (uv[:, 1] > m)
            & (uv[:, 1] < take.intr.height - m)
        )
        if clear > margin and inside:
            return arc
        import os

        if os.environ.get("ARCDBG"):
            print("ARC", arc.round(3), "clear mm", round(clear * 1e3, 1), "inside", inside)
        score = clear + (1.0 if inside else 0.0)  # in view first, then the most clearance
        if score > best_clear:
            best, best_clear = arc, score
    return best


def approach(ctx: Context, g: grasp_mod.Grasp, T: np.ndarray):
    """Reach to the stand-off and move in to the pre-shape. When the stand-off is beside the
    object (side grasps), the hand first reaches a hover point above it, where the whole hand
    clears the object's top by 3 cm, and comes down from there: the hand turns and opens in free
    space instead of sweeping its fingers through the object."""
    take = ctx.take
    far, pre = pre_grasp(ctx, g, T)
    ctx.note("approach", grasp=g.name, kind=g.kind, ik_error_mm=round(g.error * 1e3, 1))
    top = float((take._vertices @ T[:3, :3].T + T[:3, 3])[:, 2].max())
    f = ctx.ik.features(_object_frame_poses(T, far[None]))
    lowest = float((f["probes"].reshape(-1, 3) @ T[:3, :3].T + T[:3, 3])[:, 2].min()) - 0.013
    lift_by = top + 0.03 - lowest
    if lift_by > 0.01:
        hover = far.copy()
        hover[2] += lift_by
        yield from move(ctx, hover, arc=plan_arc(ctx, take.target, hover, T))
        yield from move(ctx, far, speed=ctx.cfg["fine_speed"] * 2)
    else:
        yield from move(ctx, far, arc=plan_arc(ctx, take.target, far, T))
    yield from move(ctx, pre, speed=ctx.cfg["fine_speed"], minimum=0.5)
    yield from settle(ctx, T)


def close(ctx: Context, g: grasp_mod.Grasp, T: np.ndarray):
    """Close the grasping fingers until each touches the object, then squeeze all together.

    Each finger first goes to the IK's pre-contact angles, then moves its pad into the object
    along ``g.press`` (joint direction of a pad motion along -normal) at ``close_speed``; a
    finger that touches stops there (so the first does not push the object away). The squeeze
    then holds each finger past its contact angle by an offset o along ``press`` (at least
    ``min_squeeze_rad``), where kp * o * |press| is its share of a grip force of
    ``grip_safety`` x m (g + accel_max) / (2 mu) per side (virtual work).
    """
    take, c = ctx.take, ctx.cfg
    target = take.target.copy()
    goal = _world_pose(T, g.pose)
    touched: dict[int, np.ndarray] = {}
    # N per side (mu = 1); a long object loads the grip with torques too (its inertia about the
    # grip grows with its length), so objects longer than 10 cm are held proportionally firmer
    n_side = (
        c["grip_safety"] * ctx.mass * (9.81 + c["accel_max"]) / 2.0 * max(1.0, float(ctx.extents.max()) / 0.1)
    )
    ctx.note("close", grasp=g.name)
    t_end = take.t + c["close_timeout"]
    rate_to_goal = c["finger_rate"] / take.fps
    step = c["close_speed"] / take.fps  # m of pad travel per frame
    reached = {k: False for k in g.fingers}
    while take.t < t_end and len(touched) < len(g.fingers):
        contacts = take.finger_contacts()
        cur = take.hand_pose()
        for k in g.fingers:
            j = slice(6 + 4 * k, 10 + 4 * k)
            if k in touched:
                continue
            if contacts[k]:
                touched[k] = cur[j].copy()
                target[j] = cur[j] + 0.0005 * g.press[k]  # rest on the surface
                continue
            if not reached[k]:
                target[j] += np.clip(goal[j] - target[j], -rate_to_goal, rate_to_goal)
                reached[k] = bool(np.allclose(target[j], goal[j], atol=1e-4))
            else:
                target[j] += step * g.press[k]
        for k in range(4):
            if k not in g.fingers:
                j = slice(6 + 4 * k, 10 + 4 * k)
                target[j] += np.clip(CURLED - target[j], -rate_to_goal, rate_to_goal)
        target[6:] = np.clip(target[6:], _RANGES[6:, 0], _RANGES[6:, 1])
        yield Hold(target.copy())
    if 4 not in touched or len(touched) < 2:
        raise Rejected("grasp_failed", f"{g.name}: fingers found no grip (touching: {sorted(touched)})")
    n_fingers = max(1, sum(1 for k in touched if k != 4))
    squeezed = target.copy()
    for k, q_contact in touched.items():
        j = slice(6 + 4 * k, 10 + 4 * k)
        force = n_side if k == 4 else n_side / n_fingers
        norm = float(np.linalg.norm(g.press[k]))
        # joint offset along the press direction: the force share, but at least a firm grip
        offset = max(force / (c["finger_kp"] * norm), c["min_squeeze_rad"])
        squeezed[j] = q_contact + offset * g.press[k] / norm
    squeezed[6:] = np.clip(squeezed[6:], _RANGES[6:, 0], _RANGES[6:, 1])
    if g.kind == "power":  # the palm closes its clearance and pushes back against the fingers
        squeezed[:3] -= T[:3, :3] @ g.approach * c["palm_press_mm"] * 1e-3
    ctx.note("squeeze", fingers=sorted(int(k) for k in touched))
    yield from move(ctx, squeezed, minimum=0.25)
    yield from hold(ctx, 0.1)


def lift(ctx: Context, height: float):
    take = ctx.take
    z0 = take.object_com()[2]
    take.start_holding()
    ctx.note("lift", height=height)
    pose = take.target.copy()
    pose[2] += height
    yield from move(ctx, pose, speed=ctx.cfg["lift_speed"])
    if take.object_com()[2] - z0 < 0.5 * height:
        raise Rejected("drop", f"object stayed on the table when lifted (frame {take.frame})")


def _clamp_workspace(ctx: Context, centre: np.ndarray) -> np.ndarray:
    lo, hi = np.array(ctx.cfg["workspace_lo"]), np.array(ctx.cfg["workspace_hi"])
    return np.clip(centre, lo, hi)


def rotate(ctx: Context):
    """Turn the held object about its centre: mostly about the vertical and the view axis."""
    take, rng = ctx.take, ctx.rng
    axis = rng.normal(size=3) * [0.6, 0.8, 1.0]
    axis /= np.linalg.norm(axis)
    angle = rng.uniform(0.4, 1.1) * rng.choice([-1, 1])
    R = rotvec_to_mat(axis * angle)
    ctx.note("rotate", axis=axis, angle=angle)
    yield from move(ctx, _about(take.target, R, take.object_com(), np.zeros(3)))


def translate(ctx: Context):
    take, rng = ctx.take, ctx.rng
    c = take.object_com()
    goal = _clamp_workspace(ctx, c + rng.uniform([-0.12, -0.06, -0.05], [0.12, 0.06, 0.06]))
    ctx.note("translate", delta=goal - c)
    pose = take.target.copy()
    pose[:3] += goal - c
    yield from move(ctx, pose)


def shake(ctx: Context):
    take, rng = ctx.take, ctx.rng
    amp = np.zeros(6)
    if rng.random() < 0.6:
        d = rng.normal(size=3)
        amp[:3] = d / np.linalg.norm(d) * rng.uniform(0.012, 0.025)
    else:
        d = rng.normal(size=3)
        amp[3:] = d / np.linalg.norm(d) * rng.uniform(0.15, 0.3)
    hz, dur = rng.uniform(1.5, 3.0), rng.uniform(1.0, 2.0)
    ctx.note("shake", amplitude=amp, hz=hz, seconds=dur)
    mv = Move(take.t, dur, take.target.copy(), take.target.copy(), shake_amp=amp, shake_hz=hz)
    while take.t < mv.t1 - 1e-9:
        yield mv


def place(ctx: Context):
    """Turn the object back upright (its resting orientation, keeping its heading), carry it
    over a free spot of the table and lower it until it touches."""
    take, rng = ctx.take, ctx.rng
    T = take.object_matrix()
    M = T[:3, :3] @ ctx.rest_rotation.T
    yaw = np.arctan2(M[1, 0] - M[0, 1], M[0, 0] + M[1, 1])
    R_goal = rotvec_to_mat(np.array([0, 0, yaw])) @ ctx.rest_rotation
    R_delta = R_goal @ T[:3, :3].T
    com = take.object_com()
    spot = np.array([rng.uniform(-0.08, 0.08), rng.uniform(-0.04, 0.04)])
    # height of the centre of mass above the lowest point, once upright
    v = take._vertices @ R_goal.T
    com_goal_rel = R_goal @ (take.m.body_ipos[ctx.take.scene.object_body])
    com_height = com_goal_rel[2] - v[:, 2].min()
    goal_com = np.array([*spot, com_height + 0.015])
    ctx.note("place", spot=spot)
    yield from move(ctx, _about(take.target, R_delta, com, goal_com - com))
    down = take.target.copy()
    down[2] -= take.object_lowest_z() + 0.002
    yield from move(ctx, down, speed=ctx.cfg["fine_speed"], minimum=0.4)
    take.stop_holding()
    yield from hold(ctx, 0.15)


def release(ctx: Context, g: grasp_mod.Grasp, T_grasp: np.ndarray):
    """Open the fingers and withdraw along the grasp's approach direction."""
    take = ctx.take
    ctx.note("release")
    opened = take.target.copy()
    opened[6:] = g.preshape[6:]
    yield from move(ctx, opened, minimum=0.4)
    # withdraw along the approach until the open hand clears the object by 2 cm
    T = take.object_matrix()
    for d in np.arange(0.04, 0.2, 0.01):
        back = opened.copy()
        back[:3] += T_grasp[:3, :3] @ g.approach * d
        f = ctx.ik.features(_object_frame_poses(T, back[None]))
        probes = f["probes"].reshape(-1, 3)
        rad = np.repeat(f["probe_radius"], len(probes) // len(f["probe_radius"]))
        if float((ctx.ik.sdf(probes) - rad).min()) > 0.02:
            break
    yield from move(ctx, back)
    # let it settle (a curved object may rock for a moment): 1 s for a demo shape; 3 s for a
    # mesh-file object (a sphere still rocked on its hull's facets after 1 s, at rest 1.4 s later)
    for _ in range(5 if ctx.shape is not None else 15):
        yield from hold(ctx, 0.2)
        v = take.d.qvel[take.scene.object_qvel]
        if np.linalg.norm(v[:3]) < 0.01 and np.linalg.norm(v[3:]) < 0.15:
            break
    up = take.object_matrix()[:3, :3] @ ctx.rest_rotation.T @ np.array([0, 0, 1.0])
    v = take.d.qvel[take.scene.object_qvel]
    # a mesh-file object may settle in another stable pose (a cylinder rolls): its next grasp is
    # planned on the pose it rests in, so only its coming to rest counts
    tipped = up[2] < np.cos(np.radians(10)) and ctx.shape is not None
    if tipped or np.linalg.norm(v[:3]) > 0.02 or np.linalg.norm(v[3:]) > 0.3:
        state = "resting upright" if ctx.shape is not None else "at rest"
        raise Rejected("drop", f"object not {state} after placing (frame {take.frame})")


# ---------------------------------------------------------------------------------- programs
def start_pose(ctx: Context) -> np.ndarray:
    """The protocol's first pose: open hand, palm facing the camera (+y), fingers up,
    on the person's right of the object (+x), at least 10 cm from it."""
    q = np.zeros(26)
    q[:3] = [ctx.rng.uniform(0.15, 0.19), ctx.rng.uniform(-0.06, 0.02), ctx.rng.uniform(0.07, 0.10)]
    q[3:6] = [np.pi / 2 + ctx.rng.uniform(-0.1, 0.1), 0.0, ctx.rng.uniform(-0.15, 0.15)]
    q[6:] = OPEN_HAND
    return q


def protocol(ctx: Context):
    """The capture protocol's first second: the open hand held still (see ``start_pose``)."""
    ctx.note("hold_open")
    yield from hold(ctx, ctx.rng.uniform(0.9, 1.2))


def cycle(ctx: Context, kind: str, end: float):
    """One grasp cycle (a re-grasp when it is not the first): approach, close, lift, 2-4 of
    {rotate, translate, shake, pause} while time allows, place, release. ``end``: the capture's
    last second; the cycle keeps about 3.5 s for placing and releasing."""
    rng = ctx.rng
    g, T = plan(ctx, kind)
    yield from approach(ctx, g, T)
    yield from close(ctx, g, T)
    yield from lift(ctx, rng.uniform(0.05, 0.1))
    for _ in range(rng.integers(2, 5)):
        if ctx.take.t > end - 5.0:
            break
        act = rng.choice(["rotate", "translate", "shake", "pause"], p=[0.35, 0.3, 0.2, 0.15])
        if act == "pause":
            ctx.note("pause")
            yield from hold(ctx, rng.uniform(0.2, 0.6))
        else:
            yield from {"rotate": rotate, "translate": translate, "shake": shake}[act](ctx)
    yield from place(ctx)
    yield from release(ctx, g, T)


def rest(ctx: Context):
    """End of the take: the hand opens and stays where it is."""
    ctx.note("rest")
    pose = ctx.take.target.copy()
    pose[6:] = OPEN_HAND
    yield from move(ctx, pose)
    while True:
        yield Hold(ctx.take.target.copy())


CYCLE_SECONDS = 7.0  # a cycle is started only when this much of the capture is left


_RANGES = joint_ranges()


def object_rest_pose(
    ctx_rest_rotation: np.ndarray, vertices: np.ndarray, xy: np.ndarray, yaw: float
) -> np.ndarray:
    """(7,) object pose resting on the table (lowest point at z = 0) at ``xy`` with ``yaw``."""
    R = rotvec_to_mat(np.array([0, 0, yaw])) @ ctx_rest_rotation
    z = -(vertices @ R.T)[:, 2].min()
    from hoic.geometry import mat_to_quat

    return np.concatenate([[xy[0], xy[1], z], mat_to_quat(R)])


def object_up(pose: np.ndarray, rest_rotation: np.ndarray) -> np.ndarray:
    return quat_to_mat(pose[3:]) @ rest_rotation.T @ np.array([0, 0, 1.0])
