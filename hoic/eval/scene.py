"""The evaluation scene: hand + object models placed at a trajectory's poses (Sec. 4.2).

Stateful helpers that turn a trajectory into the plain arrays ``hoic.eval.metrics`` works on:

* ``ContactProbe``: the simulator's collision models (``hoic.sim.scene.build_scene``: hand
  capsules and boxes, the object's convex parts, the table) placed at each frame's poses with
  ``mj_kinematics`` + ``mj_collision``; returns hand-object and object-table contacts. As the
  paper does for Phys. and penetration, contacts come from the collision models, not from the
  trajectory file, so every method is measured by the same code.
* ``MeshSDF``: signed distance of the reconstructed visual mesh (open3d ray casting), positive
  inside, for the penetration depth of contact points.
* ``MaskRenderer``: the object's visual mesh and the hand rendered together through the capture's
  camera (MuJoCo segmentation rendering, depth-tested), so the object mask is occluded by the hand
  (Object IoU).

Contact detection margin: the collision parts sit ``object_model.shrink_mm`` inside the visual
mesh, so a hand resting on the visual surface is that far from the collision model. A contact is
reported when the distance is below ``margin`` (m), which should exceed the shrink.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import cv2
import mujoco
import numpy as np
import trimesh

from hoic import camera, geometry, hand
from hoic.capture import Intrinsics
from hoic.object.model import OBJECT_BODY
from hoic.sim import scene as sim_scene


@dataclass(frozen=True)
class Contacts:
    """Contacts of a whole trajectory, flat like MuJoCo's contact array (K rows), world frame.

    frame (K,) frame index; pos (K, 3) MuJoCo's contact point (midway between the surfaces);
    normal (K, 3) unit, pointing into the object (the direction the hand / table pushes it);
    dist (K,) signed surface distance (m, negative = overlap); hand_point (K, 3) the point of the
    hand (or table) surface deepest towards the object; support (K,) True for object-table contacts;
    hand_body (K,) index into ``hand.HandKinematics().body_names`` of the touching hand body (-1 =
    the table).
    """

    frame: np.ndarray
    pos: np.ndarray
    normal: np.ndarray
    dist: np.ndarray
    hand_point: np.ndarray
    support: np.ndarray
    hand_body: np.ndarray

    def __len__(self) -> int:
        return len(self.frame)

    def select(self, mask: np.ndarray) -> Contacts:
        return Contacts(*(getattr(self, f)[mask] for f in self.__dataclass_fields__))


class ContactProbe:
    """Hand-object (and object-table) contacts of the collision models at given poses.

    Args:
        object_xml: object MJCF (``hoic.object.model.write_object_model``).
        table_height: world z of the table top (m), or None when the scene has no table.
        margin: contact detection distance (m) added to the object's collision geoms.
    """

    def __init__(self, object_xml: str | os.PathLike, table_height: float | None, margin: float):
        self.model = sim_scene.build_scene(object_xml, table_height)
        m = self.model
        # fps only sets n_substeps in the index, which the probe never uses: pass the physics rate
        self.index = sim_scene.SceneIndex.from_model(m, fps=1.0 / m.opt.timestep)
        self.data = mujoco.MjData(m)
        cls = self.index.geom_class
        self._table = m.geom(sim_scene.TABLE_GEOM).id if table_height is not None else -1
        for g in np.flatnonzero(cls == sim_scene.OBJECT):
            m.geom_margin[g] = margin
        self.mu = float(m.geom_friction[np.flatnonzero(cls == sim_scene.OBJECT)[0], 0])
        self.gravity = m.opt.gravity.copy()
        self.mass = self.index.mass
        self.com_local = self.index.com_local
        self.inertia_local = self.index.inertia_local

    def collision_vertices(self) -> np.ndarray:
        """(V, 3) vertices of the object's collision parts in the object frame."""
        m, out = self.model, []
        for g in np.flatnonzero(self.index.geom_class == sim_scene.OBJECT):
            if m.geom_type[g] != mujoco.mjtGeom.mjGEOM_MESH:
                continue
            k = m.geom_dataid[g]
            v = m.mesh_vert[m.mesh_vertadr[k] : m.mesh_vertadr[k] + m.mesh_vertnum[k]]
            out.append(v @ geometry.quat_to_mat(m.geom_quat[g]).T + m.geom_pos[g])
        if not out:
            raise ValueError("the object model has no mesh collision parts")
        return np.concatenate(out)

    def contacts(self, hand_pose: np.ndarray, object_pose: np.ndarray) -> Contacts:
        """Contacts for every frame of hand_pose (T, 26) and object_pose (T, 7)."""
        m, d, cls = self.model, self.data, self.index.geom_class
        oq = self.index.object_qpos
        qpos = hand.pose_to_qpos(np.asarray(hand_pose, float))
        rows: list[tuple] = []
        for t in range(len(qpos)):
            d.qpos[: sim_scene.HAND_NQ] = qpos[t]
            d.qpos[oq : oq + 7] = object_pose[t]
            mujoco.mj_kinematics(m, d)
            mujoco.mj_collision(m, d)
            n = d.ncon
            if n == 0:
                continue
            c = d.contact
            g = np.asarray(c.geom[:n])
            c1, c2 = cls[g[:, 0]], cls[g[:, 1]]
            is_hand = ((c1 == sim_scene.HAND) & (c2 == sim_scene.OBJECT)) | (
                (c1 == sim_scene.OBJECT) & (c2 == sim_scene.HAND)
            )
            is_table = ((g[:, 0] == self._table) & (c2 == sim_scene.OBJECT)) | (
                (c1 == sim_scene.OBJECT) & (g[:, 1] == self._table)
            )
            keep = is_hand | is_table
            if not keep.any():
                continue
            frame_n = np.asarray(c.frame[:n, :3])
            # MuJoCo's normal points from geom1 to geom2: flip where the object is geom1
            sign = np.where(c1 == sim_scene.OBJECT, -1.0, 1.0)[:, None]
            normal = frame_n * sign
            pos = np.asarray(c.pos[:n])
            dist = np.asarray(c.dist[:n])
            # the other surface's point: midpoint moved back by half the distance along the normal
            other = pos - normal * (0.5 * dist)[:, None]
            body = np.maximum(self.index.geom_hand_body[g[:, 0]], self.index.geom_hand_body[g[:, 1]])
            rows.append(
                (
                    np.full(keep.sum(), t),
                    pos[keep],
                    normal[keep],
                    dist[keep],
                    other[keep],
                    is_table[keep],
                    np.where(is_table, -1, body)[keep],
                )
            )
        if not rows:
            z = np.zeros((0, 3))
            return Contacts(
                np.zeros(0, np.int64), z, z, np.zeros(0), z, np.zeros(0, bool), np.zeros(0, np.int64)
            )
        cols = list(zip(*rows, strict=True))
        return Contacts(*(np.concatenate(c) for c in cols))

    def explain_motion(
        self, contacts: Contacts, object_pose: np.ndarray, fps: float, support_contacts: bool = True
    ):
        """The surface contact model (Sec. 3.2, no E_rel) on the object's finite-difference motion
        at ``object_pose`` (T, 7) with ``contacts``: (QP result, COM (T, 3), angular velocity (T, 3),
        valid (T,): frames with an acceleration). What both the Phys. metric and the heuristic's
        contact forces solve."""
        from hoic.eval import metrics
        from hoic.sim import contact_model

        T = len(object_pose)
        com = metrics.object_com_trajectory(object_pose, self.com_local)
        acc = metrics.acceleration(com, fps)
        w, wdot = metrics.angular_motion(object_pose[:, 3:7], fps)
        valid = np.isfinite(acc).all(axis=1) & np.isfinite(wdot).all(axis=1)
        R = geometry.quat_to_mat(object_pose[:, 3:7])
        res = contact_model.surface_contact_model_batch(
            contacts.frame,
            contacts.pos,
            contacts.normal,
            com,
            np.full(T, self.mass),
            R @ self.inertia_local @ np.swapaxes(R, 1, 2),
            np.nan_to_num(acc),
            np.nan_to_num(w),
            np.nan_to_num(wdot),
            self.gravity,
            mu=self.mu,
            is_support=contacts.support,
            mode="scm",
            support_contacts=support_contacts,
        )
        return res, com, w, valid


class MeshSDF:
    """Signed distance to a triangle mesh (object frame, metres), positive inside.

    The sign comes from ray parity (open3d), voted over ``nsamples`` rays so that a ray through an
    edge does not flip it; a reconstructed mesh with small holes still gives the right sign for
    points well inside.
    """

    def __init__(self, mesh: trimesh.Trimesh, nsamples: int = 3):
        import open3d as o3d

        self._scene = o3d.t.geometry.RaycastingScene()
        tm = o3d.t.geometry.TriangleMesh(
            o3d.core.Tensor(np.asarray(mesh.vertices, np.float32)),
            o3d.core.Tensor(np.asarray(mesh.faces, np.int32)),
        )
        self._scene.add_triangles(tm)
        self._nsamples = nsamples
        self._o3d = o3d

    def depth(self, points: np.ndarray) -> np.ndarray:
        """(N, 3) points in the mesh frame -> (N,) depth inside the mesh (m; negative outside)."""
        p = np.asarray(points, np.float32).reshape(-1, 3)
        if len(p) == 0:
            return np.zeros(0)
        sd = self._scene.compute_signed_distance(self._o3d.core.Tensor(p), nsamples=self._nsamples)
        return -sd.numpy().astype(float)


def points_in_object_frame(points: np.ndarray, object_pose: np.ndarray) -> np.ndarray:
    """World points (K, 3) with one object pose (K, 7) each -> object-frame coordinates (K, 3)."""
    R = geometry.quat_to_mat(np.asarray(object_pose, float)[:, 3:7])
    return np.einsum("kji,kj->ki", R, np.asarray(points, float) - np.asarray(object_pose, float)[:, :3])


class MaskRenderer:
    """Object masks occluded by the hand, through the capture's camera (MuJoCo, headless EGL).

    The scene holds the hand's collision geometry (capsules and palm boxes, group 2), the object's
    visual mesh (group 1) and optionally the table (group 0); only these groups are rendered, with
    the depth test deciding which is in front. ``scale`` renders at a fraction of the capture's
    resolution (the label mask is then reduced by area averaging).

    Args:
        object_xml: object MJCF (its visual mesh is rendered).
        intr: the capture's intrinsics with ``world_from_camera``.
        table_height: world z of the table top, or None.
        scale: render resolution / capture resolution (0 < scale <= 1).
    """

    def __init__(
        self, object_xml: str | os.PathLike, intr: Intrinsics, table_height: float | None, scale: float = 1.0
    ):
        if intr.world_from_camera is None:
            raise ValueError("MaskRenderer needs intrinsics with world_from_camera")
        self.full_size = (intr.width, intr.height)
        self.intr = intr.scaled(scale) if scale != 1.0 else intr
        spec = hand.hand_spec()
        obj = mujoco.MjSpec.from_file(str(Path(object_xml)))
        spec.attach(obj, prefix=sim_scene.OBJECT_PREFIX, frame=spec.worldbody.add_frame())
        if table_height is not None:
            spec.worldbody.add_geom(
                name=sim_scene.TABLE_GEOM,
                type=mujoco.mjtGeom.mjGEOM_PLANE,
                size=[2.0, 2.0, 0.01],
                pos=[0.0, 0.0, float(table_height)],
                group=0,
                contype=0,
                conaffinity=0,
            )
        camera.add_camera(spec, self.intr, "eval")
        spec.visual.global_.offwidth = max(self.intr.width, 64)
        spec.visual.global_.offheight = max(self.intr.height, 64)
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        m = self.model
        self._object_geom = m.geom(sim_scene.OBJECT_PREFIX + "visual").id
        jnt = m.body(sim_scene.OBJECT_PREFIX + OBJECT_BODY).jntadr[0]
        self._oq = int(m.jnt_qposadr[jnt])
        self._opt = mujoco.MjvOption()
        self._opt.geomgroup[:] = [1 if g in (0, 1, 2) else 0 for g in range(6)]
        self._renderer = mujoco.Renderer(m, self.intr.height, self.intr.width)
        self._renderer.enable_segmentation_rendering()

    def close(self) -> None:
        self._renderer.close()

    def object_mask(self, hand_pose: np.ndarray, object_pose: np.ndarray) -> np.ndarray:
        """(H, W) bool at the render resolution: pixels where the object is the nearest surface."""
        d = self.data
        d.qpos[: sim_scene.HAND_NQ] = hand.pose_to_qpos(np.asarray(hand_pose, float))
        d.qpos[self._oq : self._oq + 7] = object_pose
        mujoco.mj_kinematics(self.model, d)
        mujoco.mj_camlight(self.model, d)
        self._renderer.update_scene(d, camera="eval", scene_option=self._opt)
        seg = self._renderer.render()
        return (seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM)) & (seg[..., 0] == self._object_geom)

    def reduce_label(self, label: np.ndarray) -> np.ndarray:
        """A capture-resolution label mask at the render resolution (area average >= 0.5)."""
        if label.shape[::-1] == (self.intr.width, self.intr.height):
            return label
        small = cv2.resize(
            label.astype(np.float32), (self.intr.width, self.intr.height), interpolation=cv2.INTER_AREA
        )
        return small >= 0.5
