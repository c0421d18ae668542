"""Hand / object / background segmentation of one RGBD frame from colour hints and depth (Sec. 4.1).

No labels are used: a pixel is *foreground* when its depth lies inside ``depth_range`` and more than
``table_margin_m`` above the table plane; foreground pixels are then split into hand and object by
their chromaticity (normalised r, g: insensitive to shading) against the colour hints of
``object.yaml`` (``color_hints.object_rgb`` / ``hand_rgb``). Both colour models adapt slowly to the
pixels they confidently claim, since a hint is a nominal colour, not the one the camera sees under
the capture's light. Small blobs (noise, mixed edge pixels) are dropped.

The table margin cuts the object's lowest millimetres off as well (a box's side faces, a lying
cylinder's flanks), which the object model then never sees: its silhouette ends that high above the
table. Pixels below the margin but more than ``object_floor_m`` above the table, of the object's
colour and connected to its mask, are given back to the object's shape: ``Segmentation.object_shape``
(the object stage's fusion), not ``object`` (the fit: ICP on the band where object and table meet
made a track worse; docs/tracking.md). ``object_floor_m`` >= the margin: off.

The table plane comes from ``world_from_camera`` (world z = 0 is the table top) or, for a real capture
without one, from a RANSAC plane fit (``estimate_table_plane``), which then also defines the world
frame (``world_from_table``): z = plane normal towards the camera, gravity = -z.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from hoic.camera import from_pixels


@dataclass
class Segmentation:
    """Masks (H, W) bool at processing resolution: ``valid`` depth inside the range and above the
    table, ``hand``, ``object`` (subsets of ``valid``); ``hand_no_depth``: pixels without depth whose
    colour is the hand's (depth dropouts on the hand: unknown, not free space); ``object_shape``:
    ``object`` and its base below the table margin (module docstring), for the object's fusion;
    ``object_unopened``: the object's pixels without the opening (its thin parts: a mug's handle),
    what the refit to the finished object model fits (``hoic.tracking.refit``)."""

    valid: np.ndarray
    hand: np.ndarray
    object: np.ndarray
    hand_no_depth: np.ndarray
    object_shape: np.ndarray
    object_unopened: np.ndarray | None = None


def backproject(depth: np.ndarray, K: np.ndarray) -> np.ndarray:
    """(H, W) depth (m) -> (H, W, 3) camera-frame points (OpenCV frame)."""
    h, w = depth.shape
    u, v = np.arange(w, dtype=np.float32), np.arange(h, dtype=np.float32)
    return from_pixels(u[None, :], v[:, None], depth, K)


def chroma(rgb: np.ndarray) -> np.ndarray:
    """(..., 3) RGB -> (..., 2) normalised (r, g) = (R, G) / (R + G + B)."""
    rgb = np.asarray(rgb, np.float32)
    s = rgb.sum(axis=-1, keepdims=True) + 1.0
    return rgb[..., :2] / s


def table_plane_from_world(world_from_camera: np.ndarray) -> np.ndarray:
    """Table plane (a, b, c, d) in the camera frame, a x + b y + c z + d = height above the table."""
    T = np.asarray(world_from_camera, float)
    return np.r_[T[2, :3], T[2, 3]]


def estimate_table_plane(depth: np.ndarray, K: np.ndarray, depth_range, seed: int = 0) -> np.ndarray:
    """RANSAC plane (open3d ``segment_plane``) of the dominant surface in a frame, oriented so that
    the camera is above it (positive side). Returns (a, b, c, d) with unit (a, b, c)."""
    import open3d as o3d

    pts = backproject(depth, K).reshape(-1, 3)
    z = pts[:, 2]
    pts = pts[(z > depth_range[0]) & (z < depth_range[1])]
    if len(pts) < 500:
        raise ValueError("too few depth points to fit the table plane")
    step = max(1, len(pts) // 20000)
    pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts[::step].astype(np.float64)))
    o3d.utility.random.seed(seed)
    plane, inliers = pc.segment_plane(distance_threshold=0.006, ransac_n=3, num_iterations=300)
    plane = np.asarray(plane, float)
    plane /= np.linalg.norm(plane[:3])
    if plane[3] < 0:  # camera (origin) must lie above the table: a*0 + d > 0
        plane = -plane
    return plane


def world_from_table(plane: np.ndarray) -> np.ndarray:
    """World frame of a table plane (camera frame): origin = the camera centre's foot on the plane,
    z = plane normal (up), x = the camera's x axis projected onto the plane."""
    n = plane[:3] / np.linalg.norm(plane[:3])
    origin = -plane[3] * n
    x = np.array([1.0, 0, 0]) - n[0] * n
    x /= np.linalg.norm(x)
    y = np.cross(n, x)
    camera_from_world = np.eye(4)
    camera_from_world[:3, :3] = np.stack([x, y, n], axis=1)
    camera_from_world[:3, 3] = origin
    return np.linalg.inv(camera_from_world)


class Segmenter:
    """Colour + depth segmentation with slowly adapting colour models (see module docstring).

    Args:
        object_rgb, hand_rgb: colour hints (0-255).
        depth_range: [near, far] metres.
        plane: table plane (a, b, c, d) in the camera frame (height = a x + b y + c z + d).
        K: intrinsics (3, 3) at processing resolution.
        color_tol: maximal chromaticity distance of a pixel to its class colour.
        table_margin_m: pixels below this height above the table are table.
        object_floor_m: object-coloured pixels between this height and ``table_margin_m`` that
            touch the object's mask are the object's (its base); >= ``table_margin_m``: off.
        min_blob_px: connected components smaller than this are dropped.
        open_px: side of the square morphological opening of each class's mask before the blob
            filter (<= 1: none). An opening removes what is thinner than its side: at 3 px on a
            320-pixel-wide image it removed a mug's handle and speckled a textured body.
        adapt_rate: weight of each frame's confident pixels in the colour models (0 = fixed hints).
    """

    def __init__(
        self,
        object_rgb,
        hand_rgb,
        depth_range,
        plane,
        K,
        *,
        color_tol: float = 0.06,
        table_margin_m: float = 0.008,
        object_floor_m: float = 0.008,
        min_blob_px: int = 20,
        open_px: int = 0,
        adapt_rate: float = 0.05,
    ):
        self.c_obj = chroma(object_rgb)
        self.c_hand = chroma(hand_rgb)
        self.c_obj0, self.c_hand0 = self.c_obj.copy(), self.c_hand.copy()
        self.near, self.far = float(depth_range[0]), float(depth_range[1])
        self.plane = np.asarray(plane, np.float32)
        self.K = np.asarray(K, float)
        self.tol = color_tol
        self.margin = table_margin_m
        self.floor = object_floor_m
        self.min_blob = min_blob_px
        self.rate = adapt_rate
        self._kernel = np.ones((open_px, open_px), np.uint8) if open_px > 1 else None

    def __call__(self, color: np.ndarray, depth: np.ndarray) -> Segmentation:
        h, w = depth.shape
        u = (np.arange(w, dtype=np.float32) - self.K[0, 2]) / self.K[0, 0]
        v = (np.arange(h, dtype=np.float32) - self.K[1, 2]) / self.K[1, 1]
        a, b, c, d = self.plane
        height = depth * (a * u[None, :] + b * v[:, None] + c) + d
        valid = (depth > self.near) & (depth < self.far) & (height > self.margin)
        # colour only where the depth says foreground (a small part of the image)
        idx = np.flatnonzero(valid)
        ch, d_obj, d_hand = self._colour_distances(color, idx)
        obj = np.zeros(h * w, bool)
        hnd = np.zeros(h * w, bool)
        obj[idx] = (d_obj < self.tol) & (d_obj < d_hand)
        hnd[idx] = (d_hand < self.tol) & (d_hand <= d_obj)
        unopened = self._clean(obj.reshape(h, w), opening=False) if self._kernel is not None else None
        obj = self._clean(obj.reshape(h, w))
        hnd = self._clean(hnd.reshape(h, w))
        self._adapt(ch, obj.ravel()[idx], hnd.ravel()[idx], d_obj, d_hand)
        shape = obj
        if self.floor < self.margin and obj.any():
            shape = self._with_base(obj, color, depth, height)
        # no depth: the sensor's range ends or it lost the surface; hand-coloured such pixels may be hand
        hole = np.flatnonzero(depth.ravel() <= 0)
        nd = np.zeros(h * w, bool)
        nd[hole] = np.sqrt(((chroma(color.reshape(-1, 3)[hole]) - self.c_hand) ** 2).sum(axis=1)) < self.tol
        return Segmentation(valid, hnd, obj, nd.reshape(h, w), shape, obj if unopened is None else unopened)

    def _with_base(
        self, obj: np.ndarray, color: np.ndarray, depth: np.ndarray, height: np.ndarray
    ) -> np.ndarray:
        """``obj`` and the object-coloured pixels of the band between ``object_floor_m`` and the
        table margin that connect to it (the table under and around it is neither)."""
        band = (depth > self.near) & (depth < self.far) & (height > self.floor) & (height <= self.margin)
        idx = np.flatnonzero(band)
        if not len(idx):
            return obj
        _, d_obj, d_hand = self._colour_distances(color, idx)
        cand = np.zeros(obj.size, bool)
        cand[idx] = (d_obj < self.tol) & (d_obj < d_hand)
        both = (obj | cand.reshape(obj.shape)).astype(np.uint8)
        n, lab = cv2.connectedComponents(both, connectivity=8)
        keep = np.zeros(n, bool)
        keep[np.unique(lab[obj])] = True
        keep[0] = False
        return keep[lab]

    def _colour_distances(self, color: np.ndarray, idx: np.ndarray):
        """(chromaticity (n, 2), its distance to the object's colour model, to the hand's) of the
        pixels ``idx`` (flat indices) of ``color``."""
        ch = chroma(color.reshape(-1, 3)[idx])
        d_obj = np.sqrt(((ch - self.c_obj) ** 2).sum(axis=1))
        return ch, d_obj, np.sqrt(((ch - self.c_hand) ** 2).sum(axis=1))

    def _clean(self, mask: np.ndarray, opening: bool = True) -> np.ndarray:
        m = mask.astype(np.uint8)
        if opening and self._kernel is not None:
            m = cv2.morphologyEx(m, cv2.MORPH_OPEN, self._kernel)
        n, lab, stats, _ = cv2.connectedComponentsWithStats(m, connectivity=8)
        if n <= 1:
            return m.astype(bool)
        keep = np.zeros(n, bool)
        keep[1:] = stats[1:, cv2.CC_STAT_AREA] >= self.min_blob
        return keep[lab]

    def _adapt(self, ch, obj, hnd, d_obj, d_hand) -> None:
        """Move each colour model towards the mean chromaticity of its confident pixels, bounded to
        stay within ``color_tol`` of the hint (so it cannot drift onto another surface)."""
        if self.rate <= 0:
            return
        for name, mask, dist, c0 in (
            ("c_obj", obj, d_obj, self.c_obj0),
            ("c_hand", hnd, d_hand, self.c_hand0),
        ):
            conf = mask & (dist < 0.5 * self.tol)
            if conf.sum() < 4 * self.min_blob:
                continue
            new = (1 - self.rate) * getattr(self, name) + self.rate * ch[conf].mean(axis=0)
            off = new - c0
            n = np.linalg.norm(off)
            if n > self.tol:
                new = c0 + off * self.tol / n
            setattr(self, name, new.astype(np.float32))
