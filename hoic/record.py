"""rerun recordings of a refined capture: results/<obj>/<cap>.rrd (``rerun results/box/<cap>.rrd``).

The only module that imports rerun. One recording holds, on the timelines ``frame`` and ``time``
(seconds at the capture's frame rate)::

    world/camera                   the capture's camera (pose + pinhole), colour image under it
    world/depth_points             the depth frame back-projected to world points, coloured
    world/<method>/hand/capsules   hand capsules (kinematic: orange, hoic: blue), palm boxes
    world/<method>/object          object pose; its child ``mesh`` is the reconstructed mesh
    world/hoic/contacts            the refined motion's contact points, forces as arrows
    world/hoic/wrench/<name>       net contact force / torque, compensation and residual wrench
                                   as arrows from the object's centre of mass
    world/hoic/resets              a text log line where the refinement re-initialised
    metrics/<method>/<series>      per-frame metric series (``hoic.evaluate.SERIES``)

Refined-trajectory keys read when present: contact_frame (K,), contact_pos (K, 3),
contact_force (K, 3) (N, on the object), net_contact_force / net_contact_torque,
compensation_force / compensation_torque, residual_force / residual_torque (T, 3), resets (T,).
The file is written under a temporary name and renamed when complete.
"""

from __future__ import annotations

import logging
import os
import time
from pathlib import Path

import numpy as np
import rerun as rr
import trimesh

from hoic import geometry, hand
from hoic.capture import Capture
from hoic.object_model import OBJECT_BODY

log = logging.getLogger(__name__)

APP_ID = "hoic"
METHOD_COLOURS = {"kinematic": (235, 140, 40), "hoic": (60, 120, 230)}
OBJECT_COLOURS = {"kinematic": (235, 140, 40, 110), "hoic": (60, 180, 90, 200)}
WRENCH_KEYS = {
    "net_contact_force": ((40, 200, 40), "force"),
    "net_contact_torque": ((40, 140, 40), "torque"),
    "compensation_force": ((230, 60, 200), "force"),
    "compensation_torque": ((150, 40, 140), "torque"),
    "residual_force": ((230, 30, 30), "force"),
    "residual_torque": ((150, 20, 20), "torque"),
}


def _rr_quat(q_wxyz: np.ndarray) -> np.ndarray:
    """rerun stores quaternions as (x, y, z, w); the project's are (w, x, y, z)."""
    return np.concatenate([q_wxyz[..., 1:], q_wxyz[..., :1]], axis=-1)


def capsule_frames(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """rerun capsules run from their origin along +z: (C, 3) end points -> lengths (C,), rotations
    (C, 4) wxyz that turn +z onto b - a."""
    d = b - a
    length = np.linalg.norm(d, axis=-1)
    u = d / np.maximum(length, 1e-12)[..., None]
    axis = np.cross([0.0, 0.0, 1.0], u)
    s = np.linalg.norm(axis, axis=-1)
    angle = np.arctan2(s, u[..., 2])
    # parallel to z (angle 0) or against it (angle pi): any axis perpendicular to z works
    axis = np.where(s[..., None] > 1e-9, axis / np.maximum(s, 1e-12)[..., None], [1.0, 0.0, 0.0])
    return length, geometry.rotvec_to_quat(axis * angle[..., None])


def depth_points(
    depth: np.ndarray,
    color: np.ndarray,
    K: np.ndarray,
    world_from_camera: np.ndarray,
    stride: int,
    max_depth: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Back-project every ``stride``-th pixel of a depth frame (H, W, metres, 0 = none) into world
    points (N, 3) with their colours (N, 3) uint8."""
    v, u = np.mgrid[0 : depth.shape[0] : stride, 0 : depth.shape[1] : stride]
    z = depth[v, u]
    ok = (z > 0) & (z < max_depth)
    u, v, z = u[ok], v[ok], z[ok]
    pc = np.stack([(u - K[0, 2]) / K[0, 0] * z, (v - K[1, 2]) / K[1, 1] * z, z], axis=-1)
    T = np.asarray(world_from_camera, float)
    return pc @ T[:3, :3].T + T[:3, 3], color[v, u]


class _Hand:
    """Capsule and palm-box geometry of the hand at given poses, in rerun's terms."""

    def __init__(self):
        self.kin = hand.HandKinematics()

    def log(self, rec: rr.RecordingStream, path: str, pose: np.ndarray, colour) -> None:
        fk = self.kin.forward(pose)
        a, b, r = self.kin.capsules_world(fk)
        length, q = capsule_frames(a, b)
        rec.log(
            f"{path}/capsules",
            rr.Capsules3D(lengths=length, radii=r, translations=a, quaternions=_rr_quat(q), colors=colour),
        )
        k = self.kin
        Rb = fk.body_rot[k.box_body]
        centres = fk.body_pos[k.box_body] + np.einsum("kij,kj->ki", Rb, k.box_pos)
        rot = geometry.mat_to_quat(Rb @ k.box_rot)
        rec.log(
            f"{path}/palm",
            rr.Boxes3D(
                half_sizes=k.box_half,
                centers=centres,
                quaternions=_rr_quat(rot),
                colors=colour,
                fill_mode="solid",
            ),
        )


def write_recording(
    out: str | os.PathLike,
    capture: Capture,
    trajectories: dict[str, dict[str, np.ndarray]],
    object_mesh: trimesh.Trimesh,
    world_from_camera: np.ndarray,
    com_local: np.ndarray,
    series: dict[str, dict[str, np.ndarray]] | None = None,
    *,
    point_stride: int = 8,
    max_depth: float = 1.5,
    jpeg_quality: int = 80,
    frame_stride: int = 1,
    force_scale: float = 0.1,
    torque_scale: float = 2.0,
) -> Path:
    """Write one capture's recording (see the module docstring) atomically; returns its path.

    Args:
        out: results/<obj>/<cap>.rrd.
        capture: the raw capture (colour, depth, intrinsics).
        trajectories: method -> trajectory dict (hand_pose (T, 26), object_pose (T, 7), extras).
        object_mesh: the reconstructed visual mesh (object frame).
        world_from_camera: (4, 4) the camera in the trajectories' world frame.
        com_local: (3,) centre of mass in the object frame (wrench arrows start there).
        series: method -> name -> (T,) per-frame metric values (NaN = undefined).
        point_stride: keep every n-th depth pixel in each direction for the point cloud.
        max_depth: metres; farther depth is left out of the point cloud.
        jpeg_quality: colour images are stored JPEG-compressed.
        frame_stride: log the images and point cloud every n-th frame (poses every frame).
        force_scale / torque_scale: arrow length per newton (m/N) and per newton metre (m/(N m)).
    """
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.stem}.tmp.rrd")
    T = len(capture)
    fps = float(capture.intrinsics.fps)
    K = capture.intrinsics.K
    rec = rr.RecordingStream(APP_ID, recording_id=f"{out.parent.name}/{out.stem}")
    rec.save(str(tmp))
    try:
        _static(rec, capture, trajectories, object_mesh, world_from_camera)
        _series(rec, series or {}, T, fps)
        hand_geom = _Hand()
        t0 = last = time.time()
        for t in range(T):
            rec.set_time("frame", sequence=t)
            rec.set_time("time", duration=t / fps)
            if t % frame_stride == 0:
                color = capture.color(t)
                rec.log("world/camera/image", rr.Image(color).compress(jpeg_quality=jpeg_quality))
                pts, cols = depth_points(
                    capture.depth(t), color, K, world_from_camera, point_stride, max_depth
                )
                rec.log("world/depth_points", rr.Points3D(pts, colors=cols, radii=0.0015))
            for method, traj in trajectories.items():
                colour = METHOD_COLOURS.get(method, (150, 150, 150))
                hand_geom.log(rec, f"world/{method}/hand", traj["hand_pose"][t], colour)
                p = traj["object_pose"][t]
                rec.log(
                    f"world/{method}/object",
                    rr.Transform3D(translation=p[:3], mat3x3=geometry.quat_to_mat(p[3:7])),
                )
            if "hoic" in trajectories:
                _refined_frame(rec, trajectories["hoic"], t, com_local, force_scale, torque_scale)
            if time.time() - last > 10.0:
                last = time.time()
                rate = (t + 1) / (last - t0)
                log.info(
                    "recording %s: %d/%d frames, %.1f frames/s, ETA %.0f s",
                    out.name,
                    t + 1,
                    T,
                    rate,
                    (T - t - 1) / rate,
                )
        rec.flush()
        rec.disconnect()
        os.replace(tmp, out)
    except BaseException:
        rec.disconnect()
        tmp.unlink(missing_ok=True)
        raise
    log.info("wrote %s (%.1f MB)", out, out.stat().st_size / 1e6)
    return out


def _static(rec, capture, trajectories, mesh, world_from_camera) -> None:
    intr = capture.intrinsics
    rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    T = np.asarray(world_from_camera, float)
    rec.log("world/camera", rr.Transform3D(translation=T[:3, 3], mat3x3=T[:3, :3]), static=True)
    rec.log(
        "world/camera",
        rr.Pinhole(
            image_from_camera=intr.K, resolution=[intr.width, intr.height], camera_xyz=rr.ViewCoordinates.RDF
        ),
        static=True,
    )
    v = np.asarray(mesh.vertices, np.float32)
    f = np.asarray(mesh.faces, np.uint32)
    normals = np.asarray(mesh.vertex_normals, np.float32)
    for method in trajectories:
        colour = OBJECT_COLOURS.get(method, (150, 150, 150, 160))
        rec.log(
            f"world/{method}/object/mesh",
            rr.Mesh3D(vertex_positions=v, triangle_indices=f, vertex_normals=normals, albedo_factor=colour),
            static=True,
        )


def _series(rec, series: dict[str, dict[str, np.ndarray]], T: int, fps: float) -> None:
    """Metric time series as columns (one call per series, no per-frame logging)."""
    for method, named in series.items():
        for name, values in named.items():
            values = np.asarray(values, float)
            frames = np.flatnonzero(np.isfinite(values))
            if len(values) != T or not len(frames):
                continue
            rec.send_columns(
                f"metrics/{method}/{name}",
                indexes=[
                    rr.TimeColumn("frame", sequence=frames),
                    rr.TimeColumn("time", duration=frames / fps),
                ],
                columns=rr.Scalars.columns(scalars=values[frames]),
            )


def _refined_frame(
    rec, traj: dict, t: int, com_local: np.ndarray, force_scale: float, torque_scale: float
) -> None:
    if "contact_frame" in traj and "contact_pos" in traj:
        sel = np.asarray(traj["contact_frame"]) == t
        pos = np.asarray(traj["contact_pos"])[sel]
        rec.log("world/hoic/contacts", rr.Points3D(pos, colors=(255, 230, 0), radii=0.002))
        if "contact_force" in traj:
            rec.log(
                "world/hoic/contacts/forces",
                rr.Arrows3D(
                    origins=pos, vectors=force_scale * traj["contact_force"][sel], colors=(40, 200, 40)
                ),
            )
    p = traj["object_pose"][t]
    com = p[:3] + geometry.quat_to_mat(p[3:7]) @ com_local
    for key, (colour, kind) in WRENCH_KEYS.items():
        if key in traj:
            scale = force_scale if kind == "force" else torque_scale
            rec.log(
                f"world/hoic/wrench/{key}",
                rr.Arrows3D(origins=[com], vectors=[scale * traj[key][t]], colors=colour),
            )
    if "resets" in traj and bool(traj["resets"][t]):
        rec.log(
            "world/hoic/resets",
            rr.TextLog(f"frame {t}: simulation re-initialised from the kinematic pose", level="WARN"),
        )


def recording_entities(path: str | os.PathLike) -> dict[str, int]:
    """Read an .rrd back (rerun's RrdReader): entity path -> number of logged rows."""
    counts: dict[str, int] = {}
    for chunk in rr.chunk.RrdReader(str(path)).stream():
        counts[chunk.entity_path] = counts.get(chunk.entity_path, 0) + chunk.num_rows
    return counts


def record_file(
    out: str | os.PathLike,
    capture_dir: str | os.PathLike,
    kinematic: str | os.PathLike,
    refined: str | os.PathLike | None,
    object_dir: str | os.PathLike,
    evaluations: dict[str, str | os.PathLike] | None = None,
    **record_cfg,
) -> Path:
    """Snakemake stage: the recording of one capture from its files.

    ``evaluations``: method -> evaluation npz (``hoic.evaluate.evaluate_file`` output) whose
    per-frame series become the metric time series. ``record_cfg``: config.yaml's ``record``.
    """
    import mujoco

    from hoic.evaluate import SERIES, capture_camera, load_trajectory

    capture = Capture.open(capture_dir)
    trajectories = {"kinematic": load_trajectory(kinematic, len(capture))}  # with its world_from_camera
    if refined is not None:
        trajectories["hoic"] = load_trajectory(refined, len(capture))
    _, wfc = capture_camera(capture, trajectories["kinematic"])
    object_dir = Path(object_dir)
    mesh = trimesh.load(object_dir / "mesh.obj", force="mesh")
    com_local = mujoco.MjModel.from_xml_path(str(object_dir / "object.xml")).body(OBJECT_BODY).ipos.copy()
    series = {}
    for method, path in (evaluations or {}).items():
        with np.load(path) as z:
            series[method] = {k: z[k] for k in SERIES if k in z.files}
    return write_recording(out, capture, trajectories, mesh, wfc, com_local, series, **record_cfg)
