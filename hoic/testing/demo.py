"""A scripted reference clip for tests and benchmarks that must run before any capture exists.

The paper's demo box (39 x 61 x 106 mm, 21 g) stands on the table (z = 0); the hand lies palm
down beside its top with the middle and ring fingers resting on it, and slowly presses and curls
its fingers while the box stays put. The object model is the real one (``hoic.object.model``)
with the box itself as its single convex part (no CoACD run: a box is convex).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from hoic import geometry
from hoic.learn.dataset import Reference, assemble
from hoic.object import model as object_model
from hoic.synth.objects import box

BOX_MM = (39.0, 61.0, 106.0)
BOX_MASS = 0.021


def demo_object(out_dir: str | os.PathLike, shrink_mm: float = 1.5) -> Path:
    """Write the demo box's object model into ``out_dir``; returns object.xml."""
    out = Path(out_dir)
    xml = out / "object.xml"
    if not xml.is_file():
        mesh = box(BOX_MM)
        part = object_model.shrink_convex(mesh, shrink_mm * 1e-3)
        object_model.write_object_model(out, "box", mesh, [part], mass=BOX_MASS)
    return xml


def demo_motion(
    frames: int = 60, fps: float = 30.0, yaw: float = 0.0, shift=(0.0, 0.0), shrink_mm: float = 1.5
) -> tuple[np.ndarray, np.ndarray]:
    """Hand pose (T, 26) and object pose (T, 7) of the scripted clip, optionally turned by
    ``yaw`` (rad) about the vertical axis and shifted by ``shift`` (m) in the table plane."""
    t = np.arange(frames) / fps
    # the collision box (shrunk by shrink_mm on every side) rests on the table
    half = 0.5 * BOX_MM[2] * 1e-3 - shrink_mm * 1e-3
    top = 2.0 * half
    s = np.clip(t / max(t[-1], 1e-9), 0.0, 1.0)
    hand_pose = np.zeros((frames, 26))
    hand_pose[:, 0] = 0.0
    hand_pose[:, 1] = -0.075
    hand_pose[:, 2] = top + 0.0095 - 0.001 * s  # finger capsules (r = 10 mm) just touching the top
    for f in range(5):
        hand_pose[:, 6 + 4 * f + 1] = 0.15 * s  # MCP flexion
        hand_pose[:, 6 + 4 * f + 2] = 0.1 + 0.2 * s  # PIP
    object_pose = np.zeros((frames, 7))
    object_pose[:, 2] = half
    object_pose[:, 3] = 1.0
    R = geometry.rotvec_to_mat(np.array([0.0, 0.0, yaw]))
    off = np.array([shift[0], shift[1], 0.0])
    hand_pose[:, :3] = hand_pose[:, :3] @ R.T + off
    hand_pose[:, 3:6] = geometry.mat_to_rotvec(R @ geometry.rotvec_to_mat(hand_pose[:, 3:6]))
    object_pose[:, :3] = object_pose[:, :3] @ R.T + off
    object_pose[:, 3:] = geometry.quat_mul(geometry.mat_to_quat(R), object_pose[:, 3:])
    return hand_pose, object_pose


def demo_reference(
    out_dir: str | os.PathLike,
    frames: int = 60,
    fps: float = 30.0,
    clips: int = 1,
    yaw: float = 0.0,
    shift=(0.0, 0.0),
) -> Reference:
    """Reference with ``clips`` copies of the scripted clip (object model written to out_dir)."""
    xml = demo_object(out_dir)
    h, o = demo_motion(frames, fps, yaw, shift)
    return assemble([(0, 0, frames)] * clips, [(h, o)], fps, str(xml), 0.0, ["demo"])
