"""The RGBD camera model of every scene the project renders (the synthetic captures, the evaluation's
masks, the test fixtures): placement (``look_at``), projection, and a MuJoCo camera with exactly the
pinhole model of ``Intrinsics`` (``add_camera``).

Camera frame = OpenCV's (x right, y down, z forward), as ``intrinsics.json``'s
``world_from_camera`` stores it (CONTRIBUTING.md). MuJoCo's cameras look along their -z with +y
up, so the MuJoCo camera frame is the OpenCV frame turned by pi about x.

Pure array functions; ``mujoco_camera_fields`` gives what ``add_camera`` writes into an MjSpec
camera so that MuJoCo renders with exactly the pinhole model of ``Intrinsics`` (off-centre
principal point included; checked against projected points in tests/synth and tests/test_evaluate).
"""

from __future__ import annotations

import mujoco
import numpy as np

from hoic.capture import Intrinsics
from hoic.geometry import mat_to_quat

# MuJoCo camera axes expressed in the OpenCV camera frame (and back: the matrix is its own inverse)
CV_FROM_MJ = np.diag([1.0, -1.0, -1.0])


def look_at(eye: np.ndarray, target: np.ndarray, up: np.ndarray = (0.0, 0.0, 1.0)) -> np.ndarray:
    """(4, 4) world_from_camera of a camera at ``eye`` (m) whose optical axis passes ``target``,
    image 'up' as close to world ``up`` as possible. OpenCV axes."""
    eye, target, up = (np.asarray(v, float) for v in (eye, target, up))
    z = target - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, up)  # right = forward x up (with y down)
    if np.linalg.norm(x) < 1e-9:
        raise ValueError("camera optical axis is parallel to the up vector")
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    T = np.eye(4)
    T[:3, :3] = np.stack([x, y, z], axis=1)
    T[:3, 3] = eye
    return T


def camera_intrinsics(camera: dict, fps: float) -> Intrinsics:
    """The capture's ``Intrinsics`` (``world_from_camera`` included) of a camera configuration
    (config.yaml ``synth.camera``: width, height, fx, fy, cx, cy, depth_scale, eye, target)."""
    c = camera
    return Intrinsics(
        c["width"],
        c["height"],
        c["fx"],
        c["fy"],
        c["cx"],
        c["cy"],
        c["depth_scale"],
        fps,
        look_at(c["eye"], c["target"]),
    )


def to_pixels(points: np.ndarray, K: np.ndarray) -> np.ndarray:
    """Camera-frame points (..., 3) -> pixel coordinates (u, v) (..., 2) of the pinhole K (3, 3)
    (OpenCV frame, pixel centres at integers). Points at or behind the camera give NaN."""
    pc = np.asarray(points, float)
    K = np.asarray(K, float)
    z = pc[..., 2]
    with np.errstate(invalid="ignore", divide="ignore"):
        z = np.where(z > 1e-9, z, np.nan)
        return np.stack([K[0, 0] * pc[..., 0] / z + K[0, 2], K[1, 1] * pc[..., 1] / z + K[1, 2]], axis=-1)


def from_pixels(u: np.ndarray, v: np.ndarray, z: np.ndarray, K: np.ndarray) -> np.ndarray:
    """Pixels (u, v) at depth z (broadcastable arrays) -> camera-frame points (..., 3): the inverse
    of ``to_pixels``."""
    u, v, z = np.broadcast_arrays(u, v, z)
    return np.stack([(u - K[0, 2]) / K[0, 0] * z, (v - K[1, 2]) / K[1, 1] * z, z], axis=-1)


def project(points: np.ndarray, intr: Intrinsics) -> np.ndarray:
    """World points (..., 3) -> pixel (u, v) (..., 2) of ``intr`` (pixel centres at integers).
    Points behind the camera give NaN."""
    T = np.linalg.inv(np.asarray(intr.world_from_camera, float))
    return to_pixels(np.asarray(points, float) @ T[:3, :3].T + T[:3, 3], intr.K)


def pixel_rays(uv: np.ndarray, intr: Intrinsics) -> tuple[np.ndarray, np.ndarray]:
    """Rays through pixels (..., 2): origin (3,) and unit directions (..., 3) in world, plus
    nothing else; ``z-depth = ray distance * (direction . optical axis)``."""
    uv = np.asarray(uv, float)
    d_cam = np.stack(
        [(uv[..., 0] - intr.cx) / intr.fx, (uv[..., 1] - intr.cy) / intr.fy, np.ones(uv.shape[:-1])], axis=-1
    )
    d_cam /= np.linalg.norm(d_cam, axis=-1, keepdims=True)
    T = np.asarray(intr.world_from_camera, float)
    return T[:3, 3].copy(), d_cam @ T[:3, :3].T


def mujoco_camera_fields(intr: Intrinsics) -> dict:
    """Fields of an ``MjsCamera`` that reproduce ``intr``: pos, quat (MuJoCo camera axes),
    resolution, focal_pixel, principal_pixel, sensor_size.

    MuJoCo's ``principalpixel`` is the offset of the image centre from the principal point
    (measured: a point on the optical axis lands on pixel ((W - 1) / 2 - p_x, (H - 1) / 2 - p_y)),
    so p = ((W - 1) / 2 - cx, (H - 1) / 2 - cy) puts the optical axis at (cx, cy).
    """
    T = np.asarray(intr.world_from_camera, float)
    R_mj = T[:3, :3] @ CV_FROM_MJ
    return {
        "pos": T[:3, 3].copy(),
        "quat": mat_to_quat(R_mj),
        "resolution": [float(intr.width), float(intr.height)],
        "focal_pixel": [intr.fx, intr.fy],
        "principal_pixel": [(intr.width - 1) / 2 - intr.cx, (intr.height - 1) / 2 - intr.cy],
        # any physical size works with pixel units; 1 um pixels keep the numbers readable
        "sensor_size": [intr.width * 1e-3, intr.height * 1e-3],
    }


def add_camera(spec: mujoco.MjSpec, intr: Intrinsics, name: str) -> mujoco.MjsCamera:
    """A camera ``name`` in the world body of ``spec`` that renders ``intr`` (``mujoco_camera_fields``)."""
    cam = spec.worldbody.add_camera(name=name)
    for k, v in mujoco_camera_fields(intr).items():
        setattr(cam, k, v)
    return cam
