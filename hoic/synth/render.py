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


HIDDEN_GROUP = 5  # a geom group the camera never draws


def _camera_option() -> mujoco.MjvOption:
    """Draw the render groups only, no sites."""
    opt = mujoco.MjvOption()
    opt.geomgroup[:] = 0
    opt.geomgroup[list(RENDER_GROUPS)] = 1
    opt.sitegroup[:] = 0
    return opt


class CameraRenderer:
    """Renders the scene's fixed camera. Call ``close`` (or use as a context manager)."""

    def __init__(self, scene: Scene, width: int, height: int):
        self.scene = scene
        self.width, self.height = width, height
        self._r = mujoco.Renderer(scene.model, height, width)
        self._opt = _camera_option()

    def __enter__(self) -> CameraRenderer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        self._r.close()

    def render(self, data: mujoco.MjData) -> Frame:
        """Two passes: shaded colour, then depth. The depth pass is drawn in MuJoCo's segmentation
        mode (flat id colours, no lighting), so its colour buffer holds every pixel's geom: it is
        read back from the same pass instead of rendering a third time."""
        r, cam = self._r, self.scene.camera
        r.update_scene(data, cam, self._opt)
        rgb = r.render()
        r.enable_depth_rendering()
        r.update_scene(data, cam, self._opt)
        depth = r.render().astype(np.float32)
        r.disable_depth_rendering()
        ids = np.empty((self.height, self.width, 3), np.uint8)
        mujoco.mjr_readPixels(ids, None, r._rect, r._mjr_context)  # the depth pass's id colours
        seg = np.flipud(ids).astype(np.int32)
        segid = seg[..., 0] | (seg[..., 1] << 8) | (seg[..., 2] << 16)  # 0 = background
        scn = r.scene
        table = np.full(scn.ngeom + 2, -1, np.int32)
        for g in scn.geoms[: scn.ngeom]:
            if g.segid >= 0 and g.objtype == int(mujoco.mjtObj.mjOBJ_GEOM):
                table[g.segid + 1] = g.objid
        geom = table[np.minimum(segid, len(table) - 1)]
        return Frame(rgb, depth, geom)


def object_visible_fraction(scene: Scene, data: mujoco.MjData, width: int = 160, height: int = 120) -> float:
    """The share of the object's silhouette in the camera that the hand leaves in view: object
    pixels with the hand drawn over those with the object drawn alone (segmentation passes at a
    small size: the same field of view, a coarser count). 1.0 when the object is out of view."""
    m = scene.model
    opt = _camera_option()
    others = np.flatnonzero(
        np.isin(m.geom_group, RENDER_GROUPS) & (np.arange(m.ngeom) != scene.object_visual)
    )
    groups = m.geom_group[others].copy()
    counts = []
    with mujoco.Renderer(m, height, width) as r:
        r.enable_segmentation_rendering()
        try:
            for alone in (False, True):
                if alone:  # everything but the object out of the drawn groups
                    m.geom_group[others] = HIDDEN_GROUP
                r.update_scene(data, scene.camera, opt)
                seg = r.render()
                obj = (seg[..., 1] == mujoco.mjtObj.mjOBJ_GEOM) & (seg[..., 0] == scene.object_visual)
                counts.append(int(obj.sum()))
        finally:
            m.geom_group[others] = groups
    return counts[0] / counts[1] if counts[1] else 1.0
