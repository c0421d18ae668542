"""RGBD rendering of a hand + object + table scene through a pinhole camera (MuJoCo, headless EGL).

Used where the tracker needs pictures it knows the answer to: unit tests render short scenes of the
capsule hand and a demo object, and ``benchmarks/tracking.py`` renders the *tracked* hand and the
reconstructed mesh to measure the object IoU of the paper (Sec. 4.2: object mask occluded by the
hand vs the labelled mask). The camera follows the capture's intrinsics exactly (focal lengths and
principal point in pixels); frames are OpenCV's (x right, y down, z forward).

``add_sensor_noise`` imitates an SR300-class depth sensor (axial noise growing with distance,
Nguyen et al. 2012: sigma_z = 0.0012 + 0.0019 (z - 0.4)^2 m; edge dropouts; holes; 1 mm
quantisation).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
import trimesh

from hoic import camera, hand
from hoic.capture import Intrinsics

# MuJoCo cameras look along -z with y up; OpenCV cameras along +z with y down.


@dataclass
class RenderedFrame:
    """color (H, W, 3) uint8 RGB; depth (H, W) float32 metres (0 = nothing); hand / object (H, W)
    bool visible masks."""

    color: np.ndarray
    depth: np.ndarray
    hand: np.ndarray
    object: np.ndarray


class SceneRenderer:
    """Hand (hoic/hand/hand.xml, optionally with a thicker "skin") + one object mesh + a table.

    Args:
        intr: camera intrinsics; ``intr.world_from_camera`` must be set.
        mesh: object mesh in its body frame (metres), or None for a scene without object.
        object_rgb / hand_rgb: colours 0-255.
        skin_scale: radius factor of the hand's capsules (1 = the tracking model itself).
        table: draw a table top at world z = 0.
    """

    def __init__(
        self,
        intr: Intrinsics,
        mesh: trimesh.Trimesh | None,
        object_rgb=(200, 60, 45),
        hand_rgb=(205, 155, 125),
        skin_scale: float = 1.0,
        table: bool = True,
        table_rgb=(120, 110, 100),
    ):
        if intr.world_from_camera is None:
            raise ValueError("SceneRenderer needs intrinsics with world_from_camera")
        spec = hand.hand_spec()
        spec.visual.global_.offwidth = max(intr.width, 640)
        spec.visual.global_.offheight = max(intr.height, 480)
        spec.visual.quality.shadowsize = 0
        for g in spec.geoms:
            g.rgba = [*(np.asarray(hand_rgb) / 255.0), 1.0]
            if g.type == mujoco.mjtGeom.mjGEOM_CAPSULE:
                g.size = [g.size[0] * skin_scale, g.size[1], g.size[2]]
            g.group = 0
        if table:
            spec.worldbody.add_geom(
                name="table",
                type=mujoco.mjtGeom.mjGEOM_BOX,
                size=[0.6, 0.6, 0.02],
                pos=[0, 0, -0.02],
                rgba=[*(np.asarray(table_rgb) / 255.0), 1.0],
                contype=0,
                conaffinity=0,
            )
        self.has_object = mesh is not None
        if mesh is not None:
            spec.add_mesh(
                name="object_mesh",
                uservert=np.asarray(mesh.vertices, np.float32).ravel(),
                userface=np.asarray(mesh.faces, np.int32).ravel(),
            )
            body = spec.worldbody.add_body(name="object", mocap=True)
            body.add_geom(
                name="object",
                type=mujoco.mjtGeom.mjGEOM_MESH,
                meshname="object_mesh",
                rgba=[*(np.asarray(object_rgb) / 255.0), 1.0],
                contype=0,
                conaffinity=0,
            )
        T = np.asarray(intr.world_from_camera, float)
        camera.add_camera(spec, intr, "rgbd")
        spec.worldbody.add_light(pos=T[:3, 3] + [0, 0, 0.5], dir=[0, 0.3, -1], diffuse=[0.7] * 3)
        spec.worldbody.add_light(pos=[0.5, 0.5, 1.5], dir=[-0.3, -0.3, -1], diffuse=[0.4] * 3)
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        self.intr = intr
        self._r = mujoco.Renderer(self.model, intr.height, intr.width)
        m = self.model
        self._hand_geoms = np.array(
            [g for g in range(m.ngeom) if m.geom_bodyid[g] != 0 and m.body(m.geom_bodyid[g]).name != "object"]
        )
        self._object_geom = m.geom("object").id if mesh is not None else -1

    def close(self) -> None:
        self._r.close()

    def render(self, hand_pose: np.ndarray | None, object_pose: np.ndarray | None = None) -> RenderedFrame:
        """Render one frame. hand_pose (26,) or None (hand moved far away); object_pose (7,) world."""
        d = self.data
        nq = hand.NUM_DOF + 1
        d.qpos[:nq] = (
            hand.pose_to_qpos(hand_pose)
            if hand_pose is not None
            else hand.pose_to_qpos(np.r_[0, 0, -5.0, np.zeros(23)])
        )
        if self.has_object:
            op = object_pose if object_pose is not None else np.r_[0, 0, -5.0, 1, 0, 0, 0]
            d.mocap_pos[0] = op[:3]
            d.mocap_quat[0] = op[3:7]
        mujoco.mj_forward(self.model, d)
        r = self._r
        r.update_scene(d, camera="rgbd")
        color = r.render().copy()
        r.enable_depth_rendering()
        r.update_scene(d, camera="rgbd")
        z = r.render().copy()
        r.disable_depth_rendering()
        r.enable_segmentation_rendering()
        r.update_scene(d, camera="rgbd")
        seg = r.render().copy()
        r.disable_segmentation_rendering()
        geom_id = np.where(seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM), seg[..., 0], -1)
        far = self.model.stat.extent * self.model.vis.map.zfar
        z = np.where((geom_id >= 0) & (z < far * 0.99), z, 0.0).astype(np.float32)
        return RenderedFrame(color, z, np.isin(geom_id, self._hand_geoms), geom_id == self._object_geom)


def add_sensor_noise(depth: np.ndarray, rng: np.random.Generator, hole_frac: float = 0.01) -> np.ndarray:
    """Realistic depth degradation: axial sigma_z = 0.0012 + 0.0019 (z - 0.4)^2 m (Nguyen 2012),
    dropouts at depth discontinuities (> 2 cm jump to a neighbour, half of them), random holes
    and 1 mm quantisation. depth (H, W) metres, 0 = none; returns a new float32 array."""
    z = depth.astype(np.float64)
    valid = z > 0
    sigma = 0.0012 + 0.0019 * (z - 0.4) ** 2
    z = z + rng.standard_normal(z.shape) * sigma
    jump = np.zeros_like(valid)
    for ax in (0, 1):
        dz = np.abs(np.diff(depth, axis=ax)) > 0.02
        if ax == 0:
            jump[1:] |= dz
            jump[:-1] |= dz
        else:
            jump[:, 1:] |= dz
            jump[:, :-1] |= dz
    drop = (jump & (rng.random(z.shape) < 0.5)) | (rng.random(z.shape) < hole_frac)
    z = np.where(valid & ~drop, np.round(z * 1000.0) / 1000.0, 0.0)
    return z.astype(np.float32)


