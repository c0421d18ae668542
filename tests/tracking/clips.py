"""Short scripted RGBD clips rendered with MuJoCo, in the raw capture format, for the tracking tests.

A clip follows the capture protocol (docs/synth.md, "Capture protocol"): the hand starts open, still,
palm to the camera, fingers up, beside the object resting on the table; then it moves, turns and
closes its fingers while the object slides and turns. Rendered with a thicker "skin" than the
capsule model and with sensor noise, so the tracker never sees its own model.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import yaml

from hoic import geometry
from hoic.camera import look_at
from hoic.capture import Intrinsics, write_json, write_png
from hoic.hand import HandKinematics
from hoic.synth.objects import make_mesh
from hoic.testing.render import SceneRenderer, add_sensor_noise

FX, FY, CX, CY = 613.3, 613.3, 314.2, 234.4
BOX_RGB, HAND_RGB = (200, 60, 45), (205, 155, 125)


def camera() -> Intrinsics:
    T = look_at([0.05, -0.5, 0.4], [0.05, 0.0, 0.06])
    return Intrinsics(640, 480, FX, FY, CX, CY, world_from_camera=T)


def protocol_pose(intr: Intrinsics, pos) -> np.ndarray:
    """Open hand, fingers up (world z), palm towards the camera."""
    y = np.array([0.0, 0.0, 1.0])
    z = np.asarray(pos, float) - intr.world_from_camera[:3, 3]
    z[2] = 0.0
    z /= np.linalg.norm(z)
    R = np.stack([np.cross(y, z), y, z], axis=1)
    q = np.zeros(26)
    q[:3] = pos
    q[3:6] = geometry.mat_to_rotvec(R)
    return q


def clip_motion(intr: Intrinsics, n: int, still: int = 8, yaw0: float = 0.0, turn: float = 0.6,
                ) -> tuple[np.ndarray, np.ndarray]:
    """Hand poses (n, 26) and box poses (n, 7): still start, then a smooth move of both."""
    q0 = protocol_pose(intr, [0.17, 0.0, 0.07])
    hz = 0.053
    hands, objs = [], []
    for i in range(n):
        s = np.clip((i - still) / max(n - still - 1, 1), 0.0, 1.0)
        e = 0.5 - 0.5 * np.cos(np.pi * s)  # ease in / out
        q = q0.copy()
        q[0] -= 0.05 * e
        q[2] += 0.03 * e
        Rd = geometry.rotvec_to_mat(np.array([0.25 * e, 0.0, 0.5 * e]))
        q[3:6] = geometry.mat_to_rotvec(Rd @ geometry.rotvec_to_mat(q0[3:6]))
        for f in range(5):
            q[6 + 4 * f + 1] = 0.7 * e
            q[6 + 4 * f + 2] = 0.9 * e
            q[6 + 4 * f + 3] = 0.5 * e
        hands.append(q)
        yaw = yaw0 + turn * e
        objs.append(np.r_[0.03 * e, 0.02 * e, hz, geometry.rotvec_to_quat(np.array([0.0, 0.0, yaw]))])
    return np.array(hands), np.array(objs)


def write_clip(
    root: Path,
    n: int = 30,
    seed: int = 0,
    name: str = "box",
    cap: str = "clip_000",
    hand_visible: bool = True,
    object_visible: bool = True,
    extents=(39, 61, 106),
    yaw0: float = 0.0,
    turn: float = 0.6,
) -> Path:
    """Render a clip into root/<name>/<cap>/ (raw format, with labels) and root/<name>/object.yaml."""
    intr = camera()
    mesh = make_mesh("box", extents)
    obj_dir = root / name
    (obj_dir).mkdir(parents=True, exist_ok=True)
    hints = {"object_rgb": list(BOX_RGB), "hand_rgb": list(HAND_RGB)}
    meta = {
        "name": name,
        "mass": 0.021,
        "color_hints": hints,
        "depth_range": [0.2, 1.2],
        "mesh": "mesh.obj",
        "test_captures": [cap],
    }
    (obj_dir / "object.yaml").write_text(yaml.safe_dump(meta))
    mesh.export(obj_dir / "mesh.obj")
    out = obj_dir / cap
    hands, objs = clip_motion(intr, n, yaw0=yaw0, turn=turn)
    r = SceneRenderer(intr, mesh, object_rgb=BOX_RGB, hand_rgb=HAND_RGB, skin_scale=1.1)
    rng = np.random.default_rng(seed)
    hk = HandKinematics()
    tips3 = hk.forward(hands).tip_pos
    Tcw = np.linalg.inv(intr.world_from_camera)
    tc = geometry.transform_points(Tcw, tips3)
    px = np.stack([FX * tc[..., 0] / tc[..., 2] + CX, FY * tc[..., 1] / tc[..., 2] + CY], -1)
    for i in range(n):
        f = r.render(hands[i] if hand_visible else None, objs[i] if object_visible else None)
        depth = add_sensor_noise(f.depth, rng)
        write_png(out / "color" / f"{i:06d}.png", f.color)
        write_png(out / "depth" / f"{i:06d}.png", np.round(depth * 1000).astype(np.uint16))
        write_png(out / "labels" / "mask" / f"{i:06d}.png", (f.object * 255).astype(np.uint8))
    r.close()
    write_json(out / "intrinsics.json", intr.to_json())
    np.savez_compressed(
        out / "labels" / "labels.npz",
        hand_pose=hands,
        object_pose=objs,
        fingertips_3d=tips3,
        fingertips_px=px,
    )
    return out
