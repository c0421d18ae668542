"""Evaluation stage (Sec. 4.2): one trajectory of one test capture -> the paper's metrics.

A trajectory is any npz with ``hand_pose`` (T, 26) and ``object_pose`` (T, 7) in the world frame
(the kinematic tracker's ``kinematic.npz``, the refined ``refined.npz``, an ablation's output), so
every method is one row computed by the same code::

    evaluate_file(trajectory.npz, kinematic.npz, raw/<obj>/<cap>, work/<obj>/object, out.npz,
                  method="hoic", **config["metrics"])
    -> out.npz: per-frame series (T,) + the row of metrics.csv (``ROW_KEY``, JSON)

Metrics (``hoic.eval.metrics`` has the definitions): APE with the capture's own camera, Object IoU of the
hand-occluded render vs the label mask, Phys. by the surface contact model
(``hoic.sim.contact_model``) on the final motion, penetration of the collision-model contacts into
the reconstructed mesh, hand / object smoothness, and the 3-D errors where ground truth exists.
Where the trajectory has them (refined.npz: ``resets``, ``num_resets``, ``compensation_force``),
also its re-initialisations and the virtual (non-contact) force that held the object, as a
fraction of its weight: a method that holds the object up by a force no contact explains shows
there, not only in Phys.
Tables over all rows: ``hoic.eval.metrics_table``.
"""

from __future__ import annotations

import json
import logging
import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

from hoic import hand
from hoic.capture import Capture, CaptureError, save_npz
from hoic.eval import metrics
from hoic.eval.scene import ContactProbe, MaskRenderer, MeshSDF, points_in_object_frame
from hoic.learn.dataset import read_sequence
from hoic.sim import contact_model

log = logging.getLogger(__name__)

# the paper's six metrics (Table 2), in its order
PAPER_METRICS = ("ape_px", "obj_iou", "phys_pct", "pen_mm", "hand_smo", "obj_smo")
COLUMNS = (
    "method",
    "capture",
    *PAPER_METRICS,
    "fingertip_err_mm",
    "obj_pos_err_mm",
    "obj_rot_err_deg",
    "resets",
    "comp_pct",
)
ROW_KEY = "row_json"
# per-frame series saved beside the row (all (T,), NaN where undefined)
SERIES = (
    "ape_px",
    "obj_iou",
    "plausible",
    "residual_ratio",
    "pen_mm",
    "hand_acc",
    "obj_acc",
    "hand_contacts",
    "support_contacts",
    "fingertip_err_mm",
    "obj_pos_err_mm",
    "obj_rot_err_deg",
    "resets",
    "comp_ratio",
)
# optional trajectory arrays the metrics read, per-frame shapes (num_resets is a scalar)
OPTIONAL_SHAPES = {"resets": (), "compensation_force": (3,)}


# ground-truth arrays the metrics read (labels.npz), per-frame shapes
LABEL_SHAPES = {
    "fingertips_px": (5, 2),
    "fingertips_3d": (5, 3),
    "hand_pose": (hand.NUM_DOF,),
    "object_pose": (7,),
}


@dataclass
class Evaluation:
    """``row``: one metrics.csv row (COLUMNS; NaN = not measurable); ``series``: per-frame values."""

    row: dict
    series: dict[str, np.ndarray]


# ----------------------------------------------------------------------------------- loading


def load_trajectory(path: str | os.PathLike, n_frames: int | None = None) -> dict[str, np.ndarray]:
    """Read a trajectory npz (every array in it) and check hand_pose (T, 26) / object_pose (T, 7)
    and, when present, resets (T,), num_resets () and compensation_force (T, 3); errors name the
    file (and the first frame with a non-finite pose). Read and checked by
    ``hoic.learn.dataset.read_sequence`` (an fps field, where present, must be finite and > 0)."""
    path = Path(path)
    data = read_sequence(path, require_fps=False, missing="trajectory file not found")
    T = len(data["hand_pose"])
    if n_frames is not None and T != n_frames:
        raise CaptureError([f"{path}: {T} frames, but the capture has {n_frames}"])
    q = data["object_pose"][:, 3:]
    data["object_pose"] = np.concatenate(
        [data["object_pose"][:, :3], q / np.linalg.norm(q, axis=1, keepdims=True)], 1
    )
    _check_optional(path, data, T)
    return data


def _check_optional(path: Path, data: dict[str, np.ndarray], T: int) -> None:
    """Shapes of the optional arrays the metrics read (resets, num_resets, compensation_force):
    a wrong one would otherwise give a silently wrong Resets / Virtual force cell."""
    for key, shape in OPTIONAL_SHAPES.items():
        if key in data and data[key].shape != (T, *shape):
            raise CaptureError([f"{path}: {key!r} has shape {data[key].shape}, expected {(T, *shape)}"])
    if "resets" in data:
        if not np.isin(data["resets"], (0, 1)).all():
            raise CaptureError([f"{path}: 'resets' must be boolean (0 / 1 per frame)"])
        data["resets"] = data["resets"].astype(bool)
    if "num_resets" in data:
        n = data["num_resets"]
        if n.shape != () or not np.isfinite(n) or n < 0 or n != np.round(n):
            raise CaptureError([f"{path}: 'num_resets' must be one count >= 0, got {n!r}"])


def read_alignment(path: str | os.PathLike | None) -> dict:
    """object_from_true.json as a dict; {} when the path is None or missing."""
    if path is None or not Path(path).is_file():
        return {}
    return json.loads(Path(path).read_text())


def load_alignment(path: str | os.PathLike | None, data: dict | None = None) -> np.ndarray | None:
    """``object_from_true`` from a JSON file {"object_from_true": [[...]]}: (4, 4), or (K, 4, 4) when
    the file also lists the alignment under each symmetry of the true shape
    ("object_from_true_symmetric", see ``hoic.eval.metrics.object_pose_errors``). None when the path is
    None or missing (the object's 3-D errors are then left empty). ``data``: the file already read
    (``read_alignment``)."""
    d = read_alignment(path) if data is None else data
    if not d:
        return None
    key = "object_from_true_symmetric" if "object_from_true_symmetric" in d else "object_from_true"
    T = np.asarray(d[key], float)
    if T.shape[-2:] != (4, 4) or T.ndim not in (2, 3):
        raise CaptureError([f"{path}: {key} must be a 4x4 matrix or a list of them, got shape {T.shape}"])
    return T


def capture_camera(capture: Capture, kinematic: dict | None) -> tuple[np.ndarray, np.ndarray]:
    """K (3, 3) and world_from_camera (4, 4) of a capture: intrinsics.json's own, the world frame
    from intrinsics.json when it has one, else the one the tracker chose (kinematic.npz)."""
    intr = capture.intrinsics
    if intr.world_from_camera is not None:
        return intr.K, np.asarray(intr.world_from_camera, float)
    if kinematic is not None and "world_from_camera" in kinematic:
        return intr.K, np.asarray(kinematic["world_from_camera"], float)
    raise CaptureError(
        [f"{capture.path / 'intrinsics.json'}: no world_from_camera, and the trajectory has none"]
    )


# -------------------------------------------------------------------------------- evaluation


def evaluate_trajectory(
    traj: dict[str, np.ndarray],
    capture: Capture,
    object_dir: str | os.PathLike,
    *,
    method: str,
    world_from_camera: np.ndarray,
    object_from_true: np.ndarray | None = None,
    any_rotation: bool = False,
    phys_threshold: float = 0.01,
    contact_margin_mm: float = 2.0,
    rest_speed: float = 0.02,
    rest_angular_speed: float = 0.2,
    support_contacts: bool = True,
    table_height: float | None = 0.0,
    iou_scale: float = 1.0,
    sdf_rays: int = 3,
) -> Evaluation:
    """All metrics of one trajectory on one capture.

    Args:
        traj: ``load_trajectory`` output (hand_pose (T, 26), object_pose (T, 7), world frame; when
            present resets (T,) bool, num_resets (), compensation_force (T, 3) N on the object).
        capture: the raw capture (intrinsics, labels, masks).
        object_dir: work/<obj>/object (object.xml, mesh.obj: the reconstructed model).
        method: row name (kinematic, hoic, an ablation).
        world_from_camera: (4, 4) the capture's camera in the trajectory's world frame.
        object_from_true: (4, 4) true mesh frame -> reconstructed frame, for the object 3-D errors.
        any_rotation: every rotation is a symmetry of the true shape (a sphere): no rotation error.
        phys_threshold: (||f_res|| + ||tau_res||) / m below it is plausible (Sec. 4.2: 0.01).
        contact_margin_mm: collision distance that still counts as contact (> the parts' shrink).
        rest_speed / rest_angular_speed: m/s, rad/s; above either the object is moving, and a moving
            frame without any contact is implausible.
        support_contacts: object-table contacts join the QP (an object lying on the table is then
            explained by it); False keeps the paper's hand-object contacts only.
        table_height: world z of the table top, None when the scene has none.
        iou_scale: render resolution / capture resolution for the IoU masks.
        sdf_rays: rays voting on the inside/outside sign of the penetration SDF.
    """
    t0 = time.time()
    object_dir = Path(object_dir)
    hp, op = traj["hand_pose"], traj["object_pose"]
    T = len(hp)
    fps = float(capture.intrinsics.fps)
    labels = capture.labels() or {}
    for k, shape in LABEL_SHAPES.items():
        if k in labels and labels[k].shape != (T, *shape):
            f = capture.path / "labels" / "labels.npz"
            raise CaptureError(
                [f"{f}: {k!r} has shape {labels[k].shape}, expected {(T, *shape)} for {T} frames"]
            )
    kin = hand.kinematics()
    fk = kin.forward(hp)
    series: dict[str, np.ndarray] = {}

    # APE: fingertips through the capture's own camera
    series["ape_px"] = np.full(T, np.nan)
    if "fingertips_px" in labels:
        px = metrics.project_points(fk.tip_pos, capture.intrinsics.K, world_from_camera)
        series["ape_px"] = metrics.nanmean_rows(metrics.pixel_errors(px, labels["fingertips_px"]))
        ape = metrics.average_pixel_error(px, labels["fingertips_px"])
    else:
        ape = float("nan")

    # Object IoU: the hand-occluded render against the labelled visible-object mask
    series["obj_iou"] = _iou_series(capture, hp, op, object_dir, world_from_camera, table_height, iou_scale)
    iou = 100.0 * metrics.nanmean(series["obj_iou"])

    # contacts of the collision models at the trajectory's poses (Phys. and penetration)
    probe = ContactProbe(object_dir / "object.xml", table_height, contact_margin_mm * 1e-3)
    contacts = probe.contacts(hp, op)
    hand_c = contacts.select(~contacts.support)
    series["hand_contacts"] = np.bincount(hand_c.frame, minlength=T).astype(float)
    series["support_contacts"] = np.bincount(contacts.frame[contacts.support], minlength=T).astype(float)

    plausible, ratio, valid = _phys(
        probe, contacts, op, fps, phys_threshold, rest_speed, rest_angular_speed, support_contacts
    )
    series["plausible"] = np.where(valid, plausible.astype(float), np.nan)
    series["residual_ratio"] = np.where(valid, ratio, np.nan)
    phys = metrics.phys_percentage(plausible, valid)

    # penetration: the hand's contact points against the reconstructed visual mesh's SDF
    sdf = MeshSDF(trimesh.load(object_dir / "mesh.obj", force="mesh"), nsamples=sdf_rays)
    depth = sdf.depth(points_in_object_frame(hand_c.hand_point, op[hand_c.frame]))
    series["pen_mm"] = 1e3 * metrics.penetration_per_frame(depth, hand_c.frame, T)
    pen = metrics.mean_penetration(series["pen_mm"])

    # smoothness: 16 hand bodies (joint positions) + 5 fingertips; the object's centre of mass
    hand_pts = np.concatenate([fk.body_pos, fk.tip_pos], axis=1)
    com = metrics.object_com_trajectory(op, probe.com_local)
    series["hand_acc"] = 100.0 * metrics.acceleration_magnitude(hand_pts, fps)
    series["obj_acc"] = 100.0 * metrics.acceleration_magnitude(com, fps)

    tip_err, pos_err, rot_err = _errors_3d(
        labels, fk.tip_pos, op, object_from_true, probe.com_local, series, any_rotation
    )

    # re-initialisations and the virtual (non-contact) force on the object, where the file has them
    series["resets"] = traj["resets"].astype(float) if "resets" in traj else np.full(T, np.nan)
    if "num_resets" in traj:
        resets = float(traj["num_resets"])
    else:
        resets = float(np.sum(series["resets"])) if "resets" in traj else float("nan")
    series["comp_ratio"] = np.full(T, np.nan)
    if "compensation_force" in traj:
        series["comp_ratio"] = metrics.weight_ratio(traj["compensation_force"], probe.mass, probe.gravity)
    row = {
        "method": method,
        "capture": capture.name,
        "ape_px": ape,
        "obj_iou": iou,
        "phys_pct": phys,
        "pen_mm": pen,
        "hand_smo": metrics.smoothness(hand_pts, fps),
        "obj_smo": metrics.smoothness(com, fps),
        "fingertip_err_mm": tip_err,
        "obj_pos_err_mm": pos_err,
        "obj_rot_err_deg": rot_err,
        "resets": resets,
        "comp_pct": 100.0 * metrics.nanmean(series["comp_ratio"]),
    }
    log.info(
        "%s / %s: %d frames evaluated in %.1f s (%.0f frames/s)",
        capture.name,
        method,
        T,
        time.time() - t0,
        T / max(time.time() - t0, 1e-9),
    )
    return Evaluation(row, series)


def _iou_series(capture, hp, op, object_dir, world_from_camera, table_height, scale) -> np.ndarray:
    T = len(hp)
    out = np.full(T, np.nan)
    frames = [t for t in range(T) if (capture.path / "labels" / "mask" / f"{t:06d}.png").is_file()]
    if not frames:
        return out
    intr = capture.intrinsics
    cam = type(intr)(
        intr.width,
        intr.height,
        intr.fx,
        intr.fy,
        intr.cx,
        intr.cy,
        intr.depth_scale,
        intr.fps,
        world_from_camera,
    )
    r = MaskRenderer(object_dir / "object.xml", cam, table_height, scale)
    t0, last = time.time(), time.time()
    try:
        for i, t in enumerate(frames):
            label = capture.object_mask(t)
            if label.shape != (intr.height, intr.width):
                raise CaptureError(
                    [
                        f"{capture.path / 'labels' / 'mask' / f'{t:06d}.png'}: mask size {label.shape[::-1]} "
                        f"differs from the capture's {intr.width}x{intr.height}"
                    ]
                )
            out[t] = metrics.mask_iou(r.object_mask(hp[t], op[t]), r.reduce_label(label))
            if time.time() - last > 10.0:
                last = time.time()
                rate = (i + 1) / (last - t0)
                log.info(
                    "IoU masks: %d/%d frames, %.1f frames/s, ETA %.0f s",
                    i + 1,
                    len(frames),
                    rate,
                    (len(frames) - i - 1) / rate,
                )
    finally:
        r.close()
    return out


def _phys(probe, contacts, op, fps, threshold, rest_speed, rest_angular_speed, support_contacts):
    """Per-frame plausibility (T,), residual ratio (T,), valid (T,) (frames with an acceleration)."""
    T = len(op)
    # final motion: no E_rel term (Sec. 4.2); the metric always uses the surface contact model
    res, com, w, valid = probe.explain_motion(contacts, op, fps, support_contacts)
    vel = metrics.frame_velocity(com, fps)
    used = contacts.frame if support_contacts else contacts.frame[~contacts.support]
    in_contact = np.bincount(used, minlength=T) > 0
    moving = metrics.moving_frames(vel, w, rest_speed, rest_angular_speed)
    plausible = contact_model.phys_plausible(
        res.f_res, res.tau_res, probe.mass, threshold, moving=moving, in_contact=in_contact
    )
    ratio = (np.linalg.norm(res.f_res, axis=1) + np.linalg.norm(res.tau_res, axis=1)) / probe.mass
    return plausible & valid, ratio, valid


def _errors_3d(
    labels, tips, op, object_from_true, com_local, series, any_rotation: bool = False
) -> tuple[float, float, float]:
    T = len(op)
    for k in ("fingertip_err_mm", "obj_pos_err_mm", "obj_rot_err_deg"):
        series[k] = np.full(T, np.nan)
    tip_err = pos_err = rot_err = float("nan")
    gt_tips = labels.get("fingertips_3d")
    if gt_tips is None and "hand_pose" in labels:
        gt_tips = hand.kinematics().forward(labels["hand_pose"]).tip_pos
    if gt_tips is not None:
        series["fingertip_err_mm"] = metrics.nanmean_rows(1e3 * np.linalg.norm(tips - gt_tips, axis=-1))
        tip_err = metrics.point_errors_mm(tips, gt_tips)
    if "object_pose" in labels and object_from_true is not None:
        pos, rot = metrics.object_pose_errors(
            op, labels["object_pose"], object_from_true, com_local, any_rotation
        )
        series["obj_pos_err_mm"], series["obj_rot_err_deg"] = pos, rot
        pos_err, rot_err = metrics.nanmean(pos), metrics.nanmean(rot)
    elif "object_pose" in labels:
        log.warning("no object_from_true alignment: object 3-D errors left empty")
    return tip_err, pos_err, rot_err


# ---------------------------------------------------------------------------------- file stage


def evaluate_file(
    trajectory: str | os.PathLike,
    kinematic: str | os.PathLike,
    capture_dir: str | os.PathLike,
    object_dir: str | os.PathLike,
    out: str | os.PathLike,
    *,
    method: str,
    alignment: str | os.PathLike | None = None,
    **metrics_cfg,
) -> Evaluation:
    """Snakemake stage: evaluate ``trajectory`` and write ``out`` (npz: SERIES + ROW_KEY) atomically.

    ``kinematic`` is the tracker's output of the same capture (its world_from_camera defines the
    world frame when intrinsics.json has none); ``alignment`` a JSON with object_from_true.
    ``metrics_cfg`` is config.yaml's ``metrics`` section.
    """
    capture = Capture.open(capture_dir)
    traj = load_trajectory(trajectory, len(capture))
    kin = read_sequence(kinematic, require_fps=False, missing="kinematic trajectory not found")
    _, wfc = capture_camera(capture, kin)
    aligned = read_alignment(alignment)
    ev = evaluate_trajectory(
        traj,
        capture,
        object_dir,
        method=method,
        world_from_camera=wfc,
        object_from_true=load_alignment(alignment, aligned),
        any_rotation=bool(aligned.get("any_rotation", False)),
        **metrics_cfg,
    )
    if "symmetry_tol_mm" in aligned:
        # how the rotation error treats symmetry (stated in metrics.md; not a metric column)
        ev.row["obj_symmetries"] = int(aligned["symmetries"])
        ev.row["obj_symmetry_tol_mm"] = float(aligned["symmetry_tol_mm"])
        ev.row["obj_any_rotation"] = int(bool(aligned.get("any_rotation", False)))
    save_npz(out, **{k: ev.series[k] for k in SERIES}, **{ROW_KEY: np.array(json.dumps(ev.row))})
    return ev


def read_row(path: str | os.PathLike) -> dict:
    """The metrics.csv row stored in an evaluation npz."""
    with np.load(path) as z:
        return json.loads(str(z[ROW_KEY]))
