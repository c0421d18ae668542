"""One simulated take: the PD-driven hand moves the object only through contact, under gravity.

``Take`` owns the MuJoCo state (the stateful edge of the generator). A manipulation program
(``programs.py``) is a Python generator that, once per video frame, yields the hand's target
trajectory for the next frame (an object with ``at(times) -> (K, 26)``); the take evaluates it at
the 15 physics substeps of the frame (450 Hz simulation, 30 Hz video), writes the targets to the
position actuators, steps, and records the frame's ground truth. Between frames the program reads
the state (``object_pose``, ``finger_contacts``...) to close fingers until contact or to place
the object back on the table.

Rejection (the take is thrown away and regenerated with the next sub-seed): the object drops or
slips out while it should be held, a hand-object (or hand-table) contact penetrates more than
``max_penetration``, or hand or object leave the camera's view.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from hoic.camera import project
from hoic.capture import Intrinsics
from hoic.geometry import mat_to_quat, quat_to_mat
from hoic.hand import FINGERS, FINGERTIP_SITES, NUM_DOF, HandKinematics, pose_to_qpos, qpos_to_pose
from hoic.synth.scene import Scene


class Rejected(Exception):
    """The take broke a validity rule; ``reason`` is one of REJECT_REASONS."""

    def __init__(self, reason: str, detail: str):
        self.reason = reason
        super().__init__(f"{reason}: {detail}")


REJECT_REASONS = ("drop", "penetration", "out_of_view", "grasp_failed")


@dataclass
class Hold:
    """Constant target."""

    pose: np.ndarray

    def at(self, t: np.ndarray) -> np.ndarray:
        return np.repeat(self.pose[None], len(np.atleast_1d(t)), axis=0)


@dataclass
class FrameLog:
    """Per-frame ground truth, appended by ``Take.record``."""

    qpos: list = field(default_factory=list)  # (34,) hand qpos (27) + object pose (7)
    tips: list = field(default_factory=list)  # (5, 3)
    contact_frame: list = field(default_factory=list)
    contact_pos: list = field(default_factory=list)
    contact_normal: list = field(default_factory=list)
    contact_force: list = field(default_factory=list)
    min_dist: list = field(
        default_factory=list
    )  # deepest hand-object contact distance (m, < 0 = penetration)


class Take:
    """Simulation of one take.

    Args:
        scene: the compiled world (``scene.build_scene``).
        intr: camera (for the in-view rule).
        fps, substeps: video rate and physics steps per frame (timestep = 1 / (fps * substeps)).
        max_penetration: m, rejection threshold for hand-object and hand-table contacts.
        view_margin_px: hand and object must stay this far inside the image.
    """

    def __init__(
        self,
        scene: Scene,
        intr: Intrinsics,
        fps: float,
        substeps: int,
        max_penetration: float,
        view_margin_px: float,
    ):
        self.scene = scene
        self.m = scene.model
        self.m.opt.timestep = 1.0 / (fps * substeps)
        self.d = mujoco.MjData(self.m)
        self.intr = intr
        self.fps, self.substeps = fps, substeps
        self.max_penetration = max_penetration
        self.view_margin = view_margin_px
        self.t = 0.0
        self.frame = 0
        self.target = np.zeros(NUM_DOF)
        self.log = FrameLog()
        self.holding = False  # True while the object must stay in the hand
        self._hold_ref: np.ndarray | None = None  # object position in the palm frame at grip
        self._no_contact = 0
        m = self.m
        self._tip_sites = np.array([m.site(s).id for s in FINGERTIP_SITES])
        self._palm = m.body("palm").id
        self._obj_geoms = set(int(g) for g in scene.object_geoms)
        self._hand_geoms = set(int(g) for g in scene.hand_geoms)
        # finger of each hand geom (0..4), 5 = palm
        self._geom_finger = {}
        for g in scene.hand_geoms:
            name = m.geom(int(g)).name
            self._geom_finger[int(g)] = next((k for k, f in enumerate(FINGERS) if name.startswith(f)), 5)
        self._vertices = None
        self._kin = HandKinematics(self.m)
        m = self.m
        kp, kv = m.actuator_gainprm[:NUM_DOF, 0], -m.actuator_biasprm[:NUM_DOF, 2]
        self.lead = np.round(kv / np.maximum(kp, 1e-9), 4)

    # ------------------------------------------------------------------------------- state access
    def reset(self, hand_pose: np.ndarray, object_pose: np.ndarray) -> None:
        mujoco.mj_resetData(self.m, self.d)
        self.d.qpos[: NUM_DOF + 1] = pose_to_qpos(hand_pose)
        self.d.qpos[self.scene.object_qpos] = object_pose
        self.d.ctrl[:] = hand_pose
        self.target = np.array(hand_pose, float)
        mujoco.mj_forward(self.m, self.d)

    @property
    def dt_frame(self) -> float:
        return 1.0 / self.fps

    def hand_pose(self) -> np.ndarray:
        return qpos_to_pose(self.d.qpos[: NUM_DOF + 1])

    def object_pose(self) -> np.ndarray:
        return self.d.qpos[self.scene.object_qpos].copy()

    def object_matrix(self) -> np.ndarray:
        p = self.object_pose()
        T = np.eye(4)
        T[:3, :3] = quat_to_mat(p[3:])
        T[:3, 3] = p[:3]
        return T

    def palm_matrix(self) -> np.ndarray:
        T = np.eye(4)
        T[:3, :3] = self.d.xmat[self._palm].reshape(3, 3)
        T[:3, 3] = self.d.xpos[self._palm]
        return T

    def object_com(self) -> np.ndarray:
        return self.d.xipos[self.scene.object_body].copy()

    def kin_tips(self, poses: np.ndarray) -> np.ndarray:
        """Fingertip positions (K, 5, 3) of hand poses (K, 26) by forward kinematics."""
        return self._kin.forward(poses).tip_pos

    def set_object_vertices(self, vertices: np.ndarray) -> None:
        """Object mesh vertices (N, 3), object frame: for the in-view rule and placing."""
        self._vertices = np.asarray(vertices, float)

    def object_lowest_z(self) -> float:
        T = self.object_matrix()
        return float((self._vertices @ T[:3, :3].T + T[:3, 3])[:, 2].min())

    def _hand_object_contacts(self):
        """Yield (contact index, hand geom, object is geom2) for hand-object contacts."""
        for i in range(self.d.ncon):
            c = self.d.contact[i]
            g1, g2 = int(c.geom1), int(c.geom2)
            if g1 in self._hand_geoms and g2 in self._obj_geoms:
                yield i, g1, True
            elif g2 in self._hand_geoms and g1 in self._obj_geoms:
                yield i, g2, False

    def finger_contacts(self) -> np.ndarray:
        """(6,) bool: fingers (index..thumb) and palm touching the object now."""
        out = np.zeros(6, bool)
        for _, g, _ in self._hand_object_contacts():
            out[self._geom_finger[g]] = True
        return out

    # -------------------------------------------------------------------------------- stepping
    def run(self, program, n_frames: int, on_frame=None, until_done: bool = False) -> None:
        """Run ``program`` (generator of trajectories) for ``n_frames`` video frames; raises
        ``Rejected``. After the program ends the hand holds its last target (or, with
        ``until_done``, the run stops there)."""
        traj = Hold(self.target.copy())
        for _ in range(n_frames):
            try:
                traj = next(program)
            except StopIteration:
                if until_done:
                    return
                traj = Hold(self.target.copy())
            h = 1.0 / (self.fps * self.substeps)
            times = self.t + h * np.arange(1, self.substeps + 1)
            # PD lead: a position servo lags a moving target by kv / kp seconds; commanding the
            # trajectory that much ahead makes the hand follow the planned path, not trail it
            targets = traj.at(times)
            if self.lead.any():
                for lead in np.unique(self.lead):
                    cols = self.lead == lead
                    targets[:, cols] = traj.at(times + lead)[:, cols]
            for k in range(self.substeps):
                self.d.ctrl[:] = targets[k]
                mujoco.mj_step(self.m, self.d)
            self.t += self.dt_frame
            self.target = targets[-1].copy()
            # contacts and constraint forces consistent with the recorded state
            mujoco.mj_forward(self.m, self.d)
            self.record()
            self.check()
            if on_frame is not None:
                on_frame(self)
            self.frame += 1

    def record(self) -> None:
        d, log = self.d, self.log
        log.qpos.append(np.concatenate([d.qpos[: NUM_DOF + 1], d.qpos[self.scene.object_qpos]]))
        log.tips.append(d.site_xpos[self._tip_sites].copy())
        f6 = np.zeros(6)
        deepest = np.inf
        for i, _, obj_is_2 in self._hand_object_contacts():
            c = d.contact[i]
            mujoco.mj_contactForce(self.m, d, i, f6)
            frame = c.frame.reshape(3, 3)  # rows: normal (geom1 -> geom2), tangents
            f_world = frame.T @ f6[:3]  # force of geom1 on geom2
            sign = 1.0 if obj_is_2 else -1.0
            log.contact_frame.append(self.frame)
            log.contact_pos.append(c.pos.copy())
            log.contact_normal.append(sign * frame[0])  # from the hand into the object
            log.contact_force.append(sign * f_world)  # on the object
            deepest = min(deepest, float(c.dist))
        log.min_dist.append(deepest)

    def check(self) -> None:
        """Apply the rejection rules to the current frame."""
        d = self.d
        for i in range(d.ncon):
            c = d.contact[i]
            g1, g2 = int(c.geom1), int(c.geom2)
            hand = g1 in self._hand_geoms or g2 in self._hand_geoms
            other_hand = g1 in self._hand_geoms and g2 in self._hand_geoms
            if hand and not other_hand and c.dist < -self.max_penetration:
                what = "object" if (g1 in self._obj_geoms or g2 in self._obj_geoms) else "table"
                raise Rejected(
                    "penetration", f"hand-{what} contact {-c.dist * 1e3:.1f} mm deep at frame {self.frame}"
                )
        if self.holding:
            T_palm = self.palm_matrix()
            rel = T_palm[:3, :3].T @ (self.object_com() - T_palm[:3, 3])
            if self._hold_ref is None:
                self._hold_ref = rel
            slip = float(np.linalg.norm(rel - self._hold_ref))
            self._no_contact = 0 if self.finger_contacts().any() else self._no_contact + 1
            if slip > 0.03 or self._no_contact > 4:
                raise Rejected(
                    "drop",
                    f"object {'slipped %.0f mm' % (slip * 1e3) if slip > 0.03 else 'lost'} "
                    f"while held, frame {self.frame}",
                )
        self._check_view()

    def snapshot(self) -> dict:
        """Everything needed to rewind the take to now (``restore``)."""
        d = mujoco.MjData(self.m)
        mujoco.mj_copyData(d, self.m, self.d)
        keep = ("t", "frame", "target", "holding", "_hold_ref", "_no_contact")
        state = {
            k: (v.copy() if isinstance(v, np.ndarray) else v) for k, v in self.__dict__.items() if k in keep
        }
        state["_data"] = d
        state["_log"] = {k: len(v) for k, v in self.log.__dict__.items()}
        return state

    def restore(self, snap: dict) -> None:
        """Rewind to a ``snapshot``: simulation state and the frames recorded since are dropped."""
        mujoco.mj_copyData(self.d, self.m, snap["_data"])
        for k, v in snap.items():
            if not k.startswith("_data") and k != "_log":
                setattr(self, k, v.copy() if isinstance(v, np.ndarray) else v)
        for k, n in snap["_log"].items():
            del getattr(self.log, k)[n:]

    def start_holding(self) -> None:
        self.holding = True
        self._hold_ref = None
        self._no_contact = 0

    def stop_holding(self) -> None:
        self.holding = False

    def _check_view(self) -> None:
        T = self.object_matrix()
        groups = {"hand": np.concatenate([self.d.site_xpos[self._tip_sites], self.d.xpos[self._palm][None]])}
        if self._vertices is not None:
            groups["object"] = self._vertices[:: max(1, len(self._vertices) // 64)] @ T[:3, :3].T + T[:3, 3]
        m = self.view_margin
        for what, pts in groups.items():
            uv = project(pts, self.intr)
            inside = np.isfinite(uv).all(axis=1) & (uv[:, 0] >= m) & (uv[:, 0] <= self.intr.width - 1 - m)
            inside &= (uv[:, 1] >= m) & (uv[:, 1] <= self.intr.height - 1 - m)
            if not inside.all():
                u, v = uv[np.flatnonzero(~inside)[0]]
                raise Rejected(
                    "out_of_view", f"{what} leaves the image (pixel {u:.0f}, {v:.0f}) at frame {self.frame}"
                )

    # ------------------------------------------------------------------------------- results
    def arrays(self) -> dict[str, np.ndarray]:
        """Ground truth of the frames so far (see hoic.capture.LABEL_KEYS), world frame."""
        log = self.log
        qpos = np.array(log.qpos)
        n = len(qpos)
        return {
            "hand_pose": qpos_to_pose(qpos[:, : NUM_DOF + 1]) if n else np.zeros((0, NUM_DOF)),
            "object_pose": qpos[:, NUM_DOF + 1 :] if n else np.zeros((0, 7)),
            "fingertips_3d": np.array(log.tips).reshape(n, 5, 3),
            "contact_frame": np.array(log.contact_frame, dtype=np.int32),
            "contact_pos": np.array(log.contact_pos, float).reshape(-1, 3),
            "contact_normal": np.array(log.contact_normal, float).reshape(-1, 3),
            "contact_force": np.array(log.contact_force, float).reshape(-1, 3),
        }

    def qpos_frames(self) -> np.ndarray:
        """(T, nq) full qpos per frame, to re-pose the model for rendering."""
        return np.array(self.log.qpos)


def object_pose_from(R: np.ndarray, p: np.ndarray) -> np.ndarray:
    return np.concatenate([p, mat_to_quat(R)])
