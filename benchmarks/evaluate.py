"""Speed of the evaluation stage (hoic.eval.evaluate) on a 640x480 capture with the paper's camera.

Measures, side by side in one run, the cost per frame of each metric's stateful part and the
whole stage, and compares the two ways of rendering the hand-occluded object mask for the IoU:
MuJoCo segmentation rendering (what hoic.eval.scene uses) and open3d ray casting (a
RaycastingScene of the object mesh + hand capsule meshes rebuilt per frame).

    python benchmarks/evaluate.py [--quick]

Writes benchmarks/out/evaluate.json with flat numeric keys:
eval_fps (whole stage, frames/s), iou_mujoco_ms, iou_open3d_ms, iou_open3d_vs_mujoco,
contacts_ms, phys_qp_ms, pen_sdf_ms, frames, contacts_per_frame.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from hoic import geometry, hand  # noqa: E402
from hoic.capture import Capture, Intrinsics, write_json, write_png  # noqa: E402
from hoic.eval.evaluate import evaluate_trajectory  # noqa: E402
from hoic.eval.scene import ContactProbe, MaskRenderer, MeshSDF, points_in_object_frame  # noqa: E402
from hoic.object.model import write_object_model  # noqa: E402
from hoic.synth.objects import bottle  # noqa: E402

OUT = Path(__file__).with_name("out") / "evaluate.json"


def camera() -> Intrinsics:
    """The paper's evaluation camera (as in the authors' public implementation), 0.6 m from the
    object, looking down at 30 deg."""
    eye, target = np.array([0.0, -0.52, 0.35]), np.array([0.0, 0.0, 0.07])
    z = (target - eye) / np.linalg.norm(target - eye)
    x = np.cross(z, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    T = np.eye(4)
    T[:3, :3] = np.stack([x, np.cross(z, x), z], axis=1)
    T[:3, 3] = eye
    return Intrinsics(640, 480, 613.3, 613.3, 314.2, 234.4, 1000.0, 30.0, T)


def trajectory(T: int) -> dict:
    """A bottle lifted and turned with the open hand beside it (some capsules touch it)."""
    t = np.arange(T) / 30.0
    obj = np.zeros((T, 7))
    obj[:, 2] = 0.0655 + 0.05 * (1 - np.cos(t))
    obj[:, 3:] = geometry.rotvec_to_quat(np.outer(0.3 * np.sin(t), [0.0, 0.0, 1.0]))
    pose = np.zeros((T, 26))
    pose[:, :3] = obj[:, :3] + [0.045, -0.03, 0.0]
    pose[:, 3:6] = [0.0, -np.pi / 2, 0.0]  # palm facing -x, towards the bottle
    pose[:, 6:] = 0.4
    return {"hand_pose": pose, "object_pose": obj}


def open3d_mask(o3d, mesh, kin, intr, hand_pose, obj_pose) -> np.ndarray:
    """Hand-occluded object mask by ray casting (object mesh + capsule meshes, rebuilt per frame)."""
    import trimesh

    scene = o3d.t.geometry.RaycastingScene()
    m = mesh.copy()
    m.apply_transform(geometry.pose_to_mat(obj_pose))
    obj_id = scene.add_triangles(
        o3d.core.Tensor(m.vertices.astype(np.float32)), o3d.core.Tensor(m.faces.astype(np.uint32))
    )
    a, b, r = kin.capsules_world(kin.forward(hand_pose))
    for ai, bi, ri in zip(a, b, r, strict=True):
        c = trimesh.creation.capsule(height=float(np.linalg.norm(bi - ai)), radius=float(ri), count=[8, 8])
        zax = (bi - ai) / np.linalg.norm(bi - ai)
        R = geometry.rotvec_to_mat(
            np.cross([0, 0, 1.0], zax)
            * np.arccos(np.clip(zax[2], -1, 1))
            / max(np.linalg.norm(np.cross([0, 0, 1.0], zax)), 1e-9)
        )
        c.apply_transform(np.block([[R, ((ai + bi) / 2)[:, None]], [np.zeros((1, 3)), np.ones((1, 1))]]))
        scene.add_triangles(
            o3d.core.Tensor(c.vertices.astype(np.float32)), o3d.core.Tensor(c.faces.astype(np.uint32))
        )
    rays = o3d.t.geometry.RaycastingScene.create_rays_pinhole(
        o3d.core.Tensor(intr.K),
        o3d.core.Tensor(np.linalg.inv(intr.world_from_camera)),
        intr.width,
        intr.height,
    )
    hit = scene.cast_rays(rays)["geometry_ids"].numpy()
    return hit == obj_id


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="60 frames instead of a 25 s capture")
    args = ap.parse_args()
    T = 60 if args.quick else 750
    intr = camera()
    traj = trajectory(T)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        mesh = bottle((65, 67, 131))
        obj_dir = tmp / "object"
        write_object_model(obj_dir, "bottle", mesh, [mesh.convex_hull], mass=0.05)
        # the capture: flat images, label masks = the render at a 3 mm shifted pose
        cap = tmp / "cap"
        write_json(cap / "intrinsics.json", intr.to_json())
        gt = MaskRenderer(obj_dir / "object.xml", intr, 0.0)
        for i in range(T):
            write_png(cap / "color" / f"{i:06d}.png", np.zeros((480, 640, 3), np.uint8))
            write_png(cap / "depth" / f"{i:06d}.png", np.full((480, 640), 600, np.uint16))
            shifted = traj["object_pose"][i] + np.r_[0.003, 0, 0, 0, 0, 0, 0]
            write_png(
                cap / "labels" / "mask" / f"{i:06d}.png",
                gt.object_mask(traj["hand_pose"][i], shifted).astype(np.uint8) * 255,
            )
        gt.close()
        capture = Capture.open(cap)

        import open3d  # noqa: F401 - a one-off 2 s import, kept out of the per-frame rate

        res = {"frames": T}
        t0 = time.perf_counter()
        ev = evaluate_trajectory(
            traj, capture, obj_dir, method="bench", world_from_camera=intr.world_from_camera
        )
        res["eval_fps"] = T / (time.perf_counter() - t0)

        r = MaskRenderer(obj_dir / "object.xml", intr, 0.0)
        t0 = time.perf_counter()
        masks_mj = [r.object_mask(traj["hand_pose"][i], traj["object_pose"][i]) for i in range(T)]
        res["iou_mujoco_ms"] = 1e3 * (time.perf_counter() - t0) / T
        r.close()

        import open3d as o3d

        kin = hand.HandKinematics()
        n3 = min(T, 20)
        t0 = time.perf_counter()
        masks_o3d = [
            open3d_mask(o3d, mesh, kin, intr, traj["hand_pose"][i], traj["object_pose"][i]) for i in range(n3)
        ]
        res["iou_open3d_ms"] = 1e3 * (time.perf_counter() - t0) / n3
        res["iou_open3d_vs_mujoco"] = res["iou_open3d_ms"] / res["iou_mujoco_ms"]
        agree = [
            np.count_nonzero(a & b) / max(np.count_nonzero(a | b), 1)
            for a, b in zip(masks_mj, masks_o3d, strict=False)
        ]
        res["mujoco_open3d_mask_iou"] = float(
            np.mean(agree)
        )  # the two renderers agree (capsule tessellation aside)

        probe = ContactProbe(obj_dir / "object.xml", 0.0, 0.002)
        t0 = time.perf_counter()
        contacts = probe.contacts(traj["hand_pose"], traj["object_pose"])
        res["contacts_ms"] = 1e3 * (time.perf_counter() - t0) / T
        res["contacts_per_frame"] = len(contacts) / T

        from hoic.eval.evaluate import _phys

        t0 = time.perf_counter()
        _phys(probe, contacts, traj["object_pose"], 30.0, 0.01, 0.02, 0.2, True)
        res["phys_qp_ms"] = 1e3 * (time.perf_counter() - t0) / T

        sdf = MeshSDF(mesh)
        t0 = time.perf_counter()
        sdf.depth(points_in_object_frame(contacts.hand_point, traj["object_pose"][contacts.frame]))
        res["pen_sdf_ms"] = 1e3 * (time.perf_counter() - t0) / T
        res["phys_pct"] = ev.row["phys_pct"]
        res["obj_iou"] = ev.row["obj_iou"]

    print(f"{'quantity':<26}{'value':>12}")
    for k, v in res.items():
        print(f"{k:<26}{v:>12.3f}")
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps({k: float(v) for k, v in res.items()}, indent=1))
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
