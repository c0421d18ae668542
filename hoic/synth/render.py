"""Ideal RGB, z-depth and per-pixel geom ids of the synthetic camera (MuJoCo, headless EGL).

MuJoCo's depth rendering returns the distance along the optical axis (z-depth, what an RGBD
sensor's depth image holds), not the length of the ray through the pixel; tests/synth compares
it with ``mj_ray`` distances times the cosine to the optical axis. Only render groups 0 and 1
(room, object mesh, hand skin) are drawn: the physical hand and the object's collision parts
are invisible to the camera.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from hoic.synth.scene import RENDER_GROUPS, Scene


@dataclass
class Frame:
    rgb: np.ndarray  # (H, W, 3) uint8
    depth: np.ndarray  # (H, W) float32, metres, z-depth
    geom: np.ndarray  # (H, W) int32 geom id, -1 = nothing


class CameraRenderer:
    """Renders the scene's fixed camera. Call ``close`` (or use as a context manager)."""

    def __init__(self, scene: Scene, width: int, height: int):
        self.scene = scene
        self._r = mujoco.Renderer(scene.model, height, width)
        self._opt = mujoco.MjvOption()
        self._opt.geomgroup[:] = 0
        for g in RENDER_GROUPS:
            self._opt.geomgroup[g] = 1
        self._opt.sitegroup[:] = 0

    def __enter__(self) -> CameraRenderer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        self._r.close()

    def render(self, data: mujoco.MjData) -> Frame:
        r, cam = self._r, self.scene.camera
        r.update_scene(data, cam, self._opt)
        rgb = r.render()
        r.enable_depth_rendering()
        r.update_scene(data, cam, self._opt)
        depth = r.render().astype(np.float32)
        r.disable_depth_rendering()
        r.enable_segmentation_rendering()
        r.update_scene(data, cam, self._opt)
        seg = r.render()
        r.disable_segmentation_rendering()
        geom = np.where(seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM), seg[..., 0], -1).astype(np.int32)
        return Frame(rgb, depth, geom)
