"""Kinematic estimator over one capture: segmentation -> object ICP + TSDF -> hand fit, per frame
(Sec. 4.1). ``track_capture`` is what ``hoic track`` and the Snakemake rule ``track`` call.

Frames are processed at ``process_width`` (640x480 -> 320x240 by taking every second pixel of colour
and depth, so both stay registered and the intrinsics scale exactly). The world frame is the
capture's ``world_from_camera`` or, without one, the table plane fitted in the first usable frame
(``segmentation.estimate_table_plane``; z = table normal, gravity -z), which the output records.

Outputs (written atomically with ``hoic.capture.save_npz``):

* ``track.npz``: hand_pose (T, 26) world; object_pose_local (T, 7) world_from_local, where *local*
  is this capture's own object frame (``object_tracker``); fit_residual (T,) m (median distance of the
  observed hand points to the fitted model); hand_lost, object_lost, lost (T,) bool; object_fitness
  (T,); timestamps (T,) s; fps; K (3, 3), width, height of the raw images; world_from_camera (4, 4);
  world_estimated (bool); track_fps: frames per second of the processing (segmentation, object
  ICP + TSDF, hand fit; image decoding excluded) per second of the process's CPU time (all
  threads), i.e. on one core whatever else the machine runs; track_fps_wall per wall-clock second.
* ``fusion.npz``: the key frames the object stage fuses in the canonical frame: depth (F, h, w) uint16
  mm (every pixel of a box around the object, zero outside it; processing resolution), mask (F, h, w)
  bool object pixels, camera_from_local (F, 4, 4), frames (F,), K_proc, world_from_camera (the table
  is world z = 0: the object stage carves the space below it);
  and the capture's own TSDF surface: cloud_points / cloud_normals (P, 3), local frame.

Lost frames keep the last good pose (or the first good one, before the hand or object is found) and
are flagged; they are never smoothed over.
"""

from __future__ import annotations

import logging
import os
import time
from pathlib import Path

import numpy as np

from hoic import geometry
from hoic.capture import Capture, CaptureError, save_npz
from hoic.tracking.hand_tracker import HandTracker
from hoic.tracking.object_tracker import ObjectTracker
from hoic.tracking.segmentation import (
    Segmenter,
    estimate_table_plane,
    table_plane_from_world,
    world_from_table,
)

log = logging.getLogger(__name__)


class TrackingError(CaptureError):
    """A capture that cannot be tracked (the message names the capture and what is missing)."""


def _downsample(img: np.ndarray, stride: int) -> np.ndarray:
    return np.ascontiguousarray(img[::stride, ::stride]) if stride > 1 else img


def _proc_intrinsics(K: np.ndarray, stride: int) -> np.ndarray:
    Kp = K.copy()
    Kp[:2] /= stride  # pixel (i * stride) of the raw image is pixel i of the processed one
    return Kp


def _world_frame(
    cap: Capture, stride: int, Kp: np.ndarray, depth_range, seed: int
) -> tuple[np.ndarray, bool, int]:
    """world_from_camera and whether it was estimated; also returns the frame the plane came from."""
    if cap.intrinsics.world_from_camera is not None:
        return np.asarray(cap.intrinsics.world_from_camera, float), False, -1
    for i in range(min(len(cap), 30)):
        d = _downsample(cap.depth(i), stride)
        try:
            plane = estimate_table_plane(d, Kp, depth_range, seed=seed)
        except ValueError:
            continue
        log.warning(
            "%s: no world_from_camera in intrinsics.json; world frame estimated from the table plane "
            "of frame %d (z = table normal, gravity = -z)",
            cap.path,
            i,
        )
        return world_from_table(plane), True, i
    raise TrackingError(
        [
            f"{cap.path}: no world_from_camera in intrinsics.json and no table plane found in the "
            f"first {min(len(cap), 30)} frames (too few depth points in depth_range)"
        ]
    )


def track_capture(
    capture_dir: str | os.PathLike,
    object_meta: dict,
    out_track: str | os.PathLike,
    out_fusion: str | os.PathLike,
    *,
    seed: int = 0,
    process_width: int = 320,
    init_frames: int = 45,
    fusion_every: int = 3,
    log_every: int = 150,
    max_frames: int = 0,
    segmentation: dict | None = None,
    hand: dict | None = None,
    object: dict | None = None,  # noqa: A002 - the config section's name
) -> dict:
    """Track one capture; returns a summary (frames, lost shares, track_fps). Keyword arguments
    other than ``seed`` are the ``tracking`` config section; ``max_frames`` > 0 cuts the capture."""
    cap = Capture.open(capture_dir)
    intr = cap.intrinsics
    name = f"{cap.path.parent.name}/{cap.name}"
    stride = max(1, int(round(intr.width / process_width)))
    Kp = _proc_intrinsics(intr.K, stride)
    cap.depth(0), cap.color(0)  # a size mismatch with intrinsics.json fails here, naming the file
    T = len(cap) if max_frames <= 0 else min(len(cap), max_frames)
    depth_range = object_meta["depth_range"]
    hints = object_meta["color_hints"]
    world_from_camera, estimated, _ = _world_frame(cap, stride, Kp, depth_range, seed)
    plane = table_plane_from_world(world_from_camera)
    seg = Segmenter(hints["object_rgb"], hints["hand_rgb"], depth_range, plane, Kp, **(segmentation or {}))
    hp, wp = (intr.height + stride - 1) // stride, (intr.width + stride - 1) // stride
    obj = ObjectTracker(Kp, wp, hp, world_from_camera, seed=seed + 1, **(object or {}))
    ht = HandTracker(Kp, world_from_camera, seed=seed + 2, **(hand or {}))

    hand_pose = np.full((T, 26), np.nan)
    obj_pose = np.full((T, 7), np.nan)
    residual = np.full(T, np.nan)
    fitness = np.zeros(T)
    hand_lost = np.ones(T, bool)
    obj_lost = np.ones(T, bool)
    zero_depth: list[int] = []
    fus_depth, fus_mask, fus_pose, fus_frames = [], [], [], []
    t_proc = c_proc = 0.0
    t0 = time.perf_counter()
    for i in range(T):
        color = _downsample(cap.color(i), stride)
        depth = _downsample(cap.depth(i), stride)
        ts, cs = time.perf_counter(), time.process_time()
        if not depth.any():
            zero_depth.append(i)
            t_proc += time.perf_counter() - ts
            c_proc += time.process_time() - cs
            continue
        s = seg(color, depth)
        # hand first, kept out of the object's model at its predicted pose; then the object
        obj_pts = obj.model_points_world(obj.predict()) if obj.started else None
        obs = ht.observe(depth, s.hand, s.object, obj_pts, s.hand_no_depth)
        pose, fr, lost = ht.step(obs, allow_protocol=i < init_frames)
        if pose is not None:
            hand_pose[i] = pose
            hand_lost[i] = lost
            residual[i] = fr.residual if fr is not None else np.nan
        of = obj.step(depth, s.object)
        if obj.started:
            obj_pose[i] = geometry.mat_to_pose(of.world_from_object)
            obj_lost[i] = of.lost
            fitness[i] = of.fitness
            if not of.lost and i % fusion_every == 0:
                fus_depth.append(_roi_depth(depth, s.object))
                fus_mask.append(s.object)
                fus_pose.append(np.linalg.inv(world_from_camera) @ of.world_from_object)
                fus_frames.append(i)
        t_proc += time.perf_counter() - ts
        c_proc += time.process_time() - cs
        if (i + 1) % log_every == 0 or i + 1 == T:
            el = time.perf_counter() - t0
            log.info(
                "%s: frame %d/%d, %.1f frames/s (processing %.1f per CPU s), ETA %.0f s, hand lost %.1f %%, "
                "object lost %.1f %%",
                name,
                i + 1,
                T,
                (i + 1) / el,
                (i + 1) / max(c_proc, 1e-9),
                el / (i + 1) * (T - i - 1),
                100 * hand_lost[: i + 1].mean(),
                100 * obj_lost[: i + 1].mean(),
            )
    if zero_depth:
        log.warning(
            "%s: depth is zero everywhere in %d frame(s) (%s%s): flagged lost",
            name,
            len(zero_depth),
            ", ".join(f"{cap.depth_files[k].name}" for k in zero_depth[:5]),
            ", ..." if len(zero_depth) > 5 else "",
        )
        if len(zero_depth) == T:
            raise TrackingError([f"{cap.path / 'depth'}: depth is zero everywhere in all {T} frames"])
    if np.isnan(hand_pose).all():
        raise TrackingError(
            [
                f"{cap.path}: the hand was never found in {T} frames (no fit with >= "
                f"{ht.lost_min_points} hand pixels matched the capture protocol: open hand, palm to the "
                f"camera, in the first {init_frames} frames); check color_hints.hand_rgb in object.yaml"
            ]
        )
    if not obj.started:
        raise TrackingError(
            [
                f"{cap.path}: the object was never segmented in {T} frames (fewer than {obj.min_points} "
                f"pixels matched color_hints.object_rgb within depth_range); check object.yaml"
            ]
        )
    hand_pose = _fill_held(hand_pose)
    obj_pose = _fill_held(obj_pose)
    lost = hand_lost | obj_lost
    track_fps = T / max(c_proc, 1e-9)
    save_npz(
        out_fusion,
        depth=np.array(fus_depth, np.uint16).reshape(-1, hp, wp),
        mask=np.array(fus_mask, bool).reshape(-1, hp, wp),
        camera_from_local=np.array(fus_pose).reshape(-1, 4, 4),
        frames=np.array(fus_frames, int),
        K_proc=Kp,
        world_from_camera=world_from_camera,
        cloud_points=np.asarray(obj.volume.point_cloud().points),
        cloud_normals=np.asarray(obj.volume.point_cloud().normals),
    )
    save_npz(
        out_track,
        hand_pose=hand_pose,
        object_pose_local=obj_pose,
        fit_residual=residual,
        hand_lost=hand_lost,
        object_lost=obj_lost,
        lost=lost,
        object_fitness=fitness,
        timestamps=np.arange(T) / intr.fps,
        fps=np.float64(intr.fps),
        K=intr.K,
        width=np.int64(intr.width),
        height=np.int64(intr.height),
        world_from_camera=world_from_camera,
        world_estimated=np.bool_(estimated),
        track_fps=np.float64(track_fps),
        track_fps_wall=np.float64(T / max(t_proc, 1e-9)),
    )
    summary = {
        "capture": name,
        "frames": T,
        "hand_lost_pct": 100 * hand_lost.mean(),
        "object_lost_pct": 100 * obj_lost.mean(),
        "lost_pct": 100 * lost.mean(),
        "track_fps": track_fps,
        "track_fps_wall": T / max(t_proc, 1e-9),
        "fusion_frames": len(fus_frames),
        "median_residual_mm": 1e3 * float(np.nanmedian(residual)),
    }
    log.info("%s: done: %s", name, summary)
    return summary


def _roi_depth(depth: np.ndarray, mask: np.ndarray, margin: float = 0.5) -> np.ndarray:
    """Depth (uint16 mm) of all pixels in the object's bounding box grown by ``margin`` of its size
    (at least 16 px) on every side, zero elsewhere: the free space around the object that the object
    stage carves with, at a fraction of the storage of whole frames."""
    v, u = np.nonzero(mask)
    out = np.zeros(depth.shape, np.uint16)
    if len(v) == 0:
        return out
    mu = max(16, int(margin * (u.max() - u.min() + 1)))
    mv = max(16, int(margin * (v.max() - v.min() + 1)))
    v0, v1 = max(0, v.min() - mv), min(depth.shape[0], v.max() + mv + 1)
    u0, u1 = max(0, u.min() - mu), min(depth.shape[1], u.max() + mu + 1)
    out[v0:v1, u0:u1] = np.round(depth[v0:v1, u0:u1] * 1000).astype(np.uint16)
    return out


def _fill_held(x: np.ndarray) -> np.ndarray:
    """Rows of NaN (frames before the first good fit) take the first valid row."""
    ok = ~np.isnan(x).any(axis=1)
    if ok.any() and not ok.all():
        x = x.copy()
        x[: np.argmax(ok)] = x[np.argmax(ok)]
        for i in range(1, len(x)):  # NaN later (never expected: poses are held) would be held too
            if not ok[i]:
                x[i] = x[i - 1]
    return x


def load_track(path: str | os.PathLike) -> dict:
    with np.load(Path(path)) as z:
        return {k: z[k] for k in z.files}
