"""Recordings and review videos of a refined capture: results/<obj>/<cap>.rrd and <cap>.mp4.

The only module that imports rerun. ``rerun results/box/test_000.rrd`` opens the recording with its
embedded blueprint (``blueprint``): a large 3-D view framed on the hand and the object (the eye on
the capture camera's side, at about three times the extent of their motion), under it the camera
image with every source's projected hand skeleton, fingertips and object outline next to a legend,
and on the right tabs of time series, one plot per metric holding every method, and the wrench.

Sources and their colours, the same in the 3-D view, on the image, in the plots and in the video
(``COLOURS``); each is its own entity subtree, so the blueprint panel's eye icon toggles it::

    ground_truth  green   labels.npz: hand_pose (wireframe capsules), object_pose (the true mesh),
                          contacts (cyan arrows)
    kinematic     orange  the tracker's kinematic.npz
    heuristic     purple  heuristic.npz (hidden in the 3-D and image views by default)
    hoic          blue    the refined motion; its contacts yellow, its wrench white/magenta/red
    labels        white   2-D annotations: fingertips_px dots, the labelled visible-object mask

Entities, on the timelines ``frame`` and ``time`` (seconds at the capture's frame rate) only::

    world/camera                        the capture's camera (pose + pinhole, principal point in
                                        rerun's pixel convention: pixel centres at +0.5)
    world/camera/image                  the colour frame, JPEG
    world/camera/overlay/<src>/skeleton, /fingertips, /object    projections (pixels), per source
    world/camera/overlay/labels/fingertips, /mask                the labels
    world/depth_camera/depth            depth_cloud "image": every point_stride-th depth pixel as a
                                        16-bit PNG depth image under its own pinhole, which the
                                        viewer back-projects into the same points (grey by depth)
    world/depth_points                  depth_cloud "rgb_points": the same pixels as coloured points
    world/<src>/hand, world/<src>/hand/palm   capsules and palm boxes
    world/<src>/object, .../object/mesh       pose; the reconstructed mesh (truth: the true mesh)
    world/<src>/contacts, .../contacts/forces  contact points and forces (hoic, ground truth)
    world/hoic/wrench/force/<part>      net contact, compensation, residual force at the COM
    world/hoic/wrench/torque/<part>     the torques, to their own scale, hidden by default
    plots/<series>/<method>             hoic.eval.evaluate.SERIES, one plot per series (``PLOTS``)
    plots/wrench_force/<part>, plots/wrench_force/weight, plots/wrench_force/resets (markers),
    plots/wrench_torque/<part>          |force| (N) and |torque| (N m) of the refined motion
    legend                              markdown: colours, arrow scales (N per cm), resets

Arrow scales: ``force_scale`` m/N and ``torque_scale`` m/(N m), or None (config null): the object's
weight m g drawn 8 cm long, rounded to 1, 2 or 5 x 10^k N per cm (4-8 cm) (torques: m g times half the
object's largest extent). The legend states both; a tiny residual is drawn tiny, its size is in the
wrench plot.

Compact files: every per-frame entity is sent with ``rr.send_columns`` in chunks of at most
``CHUNK_BYTES`` / ``CHUNK_ROWS`` (no per-frame log calls, no log_time timeline); the images are
JPEG, the depth a small PNG.

The video (``results/<obj>/<cap>.mp4``, one video frame per capture frame at its frame rate): the
captured colour image once per method (kinematic, heuristic, hoic) side by side, each with that
method's projected skeleton, fingertips and object outline drawn with OpenCV, the labels in
white, and the method's per-frame APE and IoU in its title. Drawn on the CPU, no OpenGL context
(the outlines are the projected meshes' external contours), so it runs on any headless machine;
written by OpenCV's bundled FFmpeg as MPEG-4 Part 2 (``mp4v``: the one encoder every
opencv-python wheel has; plays in VLC, mpv, QuickTime, not in Chrome/Firefox).

``preview`` screenshots the real viewer (headless, software Vulkan: Debian packages
``mesa-vulkan-drivers libvulkan1``). Files are written under a temporary name and renamed when
complete. ``recording_entities``, ``recording_timelines`` and ``recording_blueprint`` read a
recording back.
"""

from __future__ import annotations

import datetime
import logging
import os
import re
import socket
import time
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import rerun as rr
import rerun.blueprint as rrb
import trimesh

from hoic import geometry, hand
from hoic.capture import Capture
from hoic.eval import metrics
from hoic.object.model import OBJECT_BODY

log = logging.getLogger(__name__)

APP_ID = "hoic"
METHODS = ("kinematic", "heuristic", "hoic")
GROUND_TRUTH = "ground_truth"
LABELS = "labels"
COLOURS = {
    GROUND_TRUTH: (40, 200, 90),
    "kinematic": (240, 150, 20),
    "heuristic": (190, 100, 230),
    "hoic": (60, 130, 255),
    LABELS: (255, 255, 255),
}
OTHER_COLOUR = (160, 160, 160)
HIDDEN = ("heuristic",)  # sources hidden in the 3-D and image views until toggled on
CONTACT_COLOURS = {"hoic": (255, 220, 0), GROUND_TRUTH: (0, 220, 230)}
WRENCH = {  # refined-trajectory <part>_force / <part>_torque -> label, colour
    "net_contact": ("net contact", (240, 240, 240)),
    "compensation": ("compensation (virtual)", (255, 60, 200)),
    "residual": ("residual", (255, 40, 40)),
}
RESET_COLOUR = (255, 80, 80)
# one plot per series of hoic.eval.evaluate.SERIES: title (unit); binary series are drawn as points
PLOTS = {
    "ape_px": "APE (px)",
    "obj_iou": "Object IoU (0-1)",
    "fingertip_err_mm": "Fingertip error (mm)",
    "obj_pos_err_mm": "Object position error (mm)",
    "obj_rot_err_deg": "Object rotation error (deg)",
    "plausible": "Physically plausible (1 = yes)",
    "residual_ratio": "Residual wrench / mass (N/kg)",
    "pen_mm": "Penetration (mm)",
    "comp_ratio": "Virtual force / weight",
    "hand_contacts": "Hand contacts (count)",
    "support_contacts": "Support contacts (count)",
    "resets": "Re-initialised (1 = yes)",
    "hand_acc": "Hand acceleration (cm/s^2)",
    "obj_acc": "Object acceleration (cm/s^2)",
}
BINARY_SERIES = ("plausible", "resets")
PLOT_TABS = {
    "accuracy": ("ape_px", "obj_iou", "fingertip_err_mm", "obj_pos_err_mm", "obj_rot_err_deg"),
    "physics": ("plausible", "residual_ratio", "pen_mm", "comp_ratio", "hand_contacts", "support_contacts"),
    "smoothness": ("hand_acc", "obj_acc", "resets"),
}
CHUNK_BYTES = 2 * 1024 * 1024  # rerun's object-store chunk size target
CHUNK_ROWS = 4096
WEIGHT_ARROW_CM = 8.0  # automatic force scale: the object's weight is drawn at most this long
DEPTH_CLOUDS = ("image", "rgb_points", "none")


# ------------------------------------------------------------------------------------ geometry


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


def depth_png(depth: np.ndarray, stride: int, max_depth: float) -> bytes:
    """Every ``stride``-th pixel of a depth frame (metres) as a 16-bit PNG in millimetres, 0 (no
    depth) beyond ``max_depth``: the pixels ``depth_points`` back-projects."""
    d = np.asarray(depth, np.float64)[::stride, ::stride]
    mm = np.where((d > 0) & (d < max_depth), np.round(d * 1000.0), 0).astype(np.uint16)
    ok, buf = cv2.imencode(".png", mm)
    if not ok:
        raise RuntimeError("could not encode a depth frame as PNG")
    return buf.tobytes()


def stride_pinhole(K: np.ndarray, stride: int) -> np.ndarray:
    """Intrinsics (rerun's pixel convention) of the image of every ``stride``-th pixel of an image
    with OpenCV intrinsics ``K``: small pixel j is full pixel j * stride."""
    Ks = np.array(K, float)
    Ks[0, 0] /= stride
    Ks[1, 1] /= stride
    Ks[0, 2] = K[0, 2] / stride + 0.5
    Ks[1, 2] = K[1, 2] / stride + 0.5
    return Ks


def outline_px(tri_px: np.ndarray, width: int, height: int, epsilon: float = 0.7) -> list[np.ndarray]:
    """The external outline of projected triangles (F, 3, 2) (pixels, OpenCV convention; rows with
    NaN are left out) within a width x height image: closed polygons (n, 2).

    Every triangle's edges are drawn (lines add up, where a filled polygon list would cancel where
    triangles overlap); the outer contour of the drawn net is the silhouette's outline."""
    tri = tri_px[np.isfinite(tri_px).all(axis=(1, 2))]
    if not len(tri):
        return []
    lim = 4.0 * max(width, height)
    tri = np.round(np.clip(tri, -lim, lim) * 4.0).astype(np.int32)  # 2 fractional bits
    net = np.zeros((height, width), np.uint8)
    cv2.polylines(net, list(tri), True, 1, 1, cv2.LINE_8, 2)
    return mask_outline(net, epsilon)


def mask_outline(mask: np.ndarray, epsilon: float = 0.7) -> list[np.ndarray]:
    """External contours of a mask as closed polygons (n, 2) (pixel centres), simplified to
    ``epsilon`` px."""
    contours, _ = cv2.findContours(mask.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    out = []
    for c in contours:
        c = cv2.approxPolyDP(c, epsilon, True)[:, 0, :].astype(float)
        if len(c) >= 2:
            out.append(c)
    return out


def nice_scale(x: float) -> float:
    """x rounded up to 1, 2 or 5 x 10^k."""
    if not np.isfinite(x) or x <= 0:
        return 1.0
    e = 10.0 ** np.floor(np.log10(x))
    return float(next(s for s in (1.0, 2.0, 5.0, 10.0) if x <= s * e * (1 + 1e-9)) * e)


class _HandGeometry:
    """Batched hand geometry of poses (T, 26): capsules, palm boxes, skeleton and fingertips."""

    def __init__(self):
        self.kin = hand.kinematics()
        m = hand.load_hand_model()
        local = {int(b): i for i, b in enumerate(self.kin.body_ids)}
        parent = [local.get(int(m.body_parentid[b]), -1) for b in self.kin.body_ids]
        # one chain per finger: palm -> proximal -> middle -> distal bodies, then the fingertip
        self.chains = []
        for tb in self.kin.tip_body:
            chain, b = [], int(tb)
            while b >= 0:
                chain.append(b)
                b = parent[b]
            self.chains.append(chain[::-1])

    def compute(self, pose: np.ndarray) -> dict[str, np.ndarray]:
        k = self.kin
        fk = k.forward(pose)
        a, b, r = k.capsules_world(fk)
        T, C = a.shape[:2]
        length, q = capsule_frames(a.reshape(-1, 3), b.reshape(-1, 3))
        Rb = fk.body_rot[:, k.box_body]
        centres = fk.body_pos[:, k.box_body] + np.einsum("tkij,kj->tki", Rb, k.box_pos)
        box_q = geometry.mat_to_quat(Rb @ k.box_rot)
        skeleton = np.stack(
            [
                np.concatenate([fk.body_pos[:, c], fk.tip_pos[:, i : i + 1]], axis=1)
                for i, c in enumerate(self.chains)
            ],
            axis=1,
        )  # (T, 5 fingers, joints + tip, 3)
        return {
            "cap_start": a,
            "cap_length": length.reshape(T, C),
            "cap_quat": q.reshape(T, C, 4),
            "cap_radius": r,
            "box_centre": centres,
            "box_quat": box_q,
            "box_half": k.box_half,
            "skeleton": skeleton,
            "tips": fk.tip_pos,
            "root": fk.body_pos[:, 0],
        }


# ------------------------------------------------------------------------------------ sources


@dataclass
class GroundTruth:
    """What a capture's labels say, in the trajectories' world frame. Any field may be None."""

    hand_pose: np.ndarray | None = None  # (T, 26)
    object_pose: np.ndarray | None = None  # (T, 7), a pose of the true mesh's frame
    mesh: trimesh.Trimesh | None = None  # the true mesh
    fingertips_px: np.ndarray | None = None  # (T, 5, 2), OpenCV pixels
    contact_frame: np.ndarray | None = None  # (K,)
    contact_pos: np.ndarray | None = None  # (K, 3)
    contact_force: np.ndarray | None = None  # (K, 3) N on the object
    masks: bool = False  # the capture has labels/mask/<frame>.png


def ground_truth(capture: Capture, true_mesh: str | os.PathLike | None = None) -> GroundTruth | None:
    """The capture's labels (labels.npz, labels/mask/) as a GroundTruth, None without labels.
    Arrays whose shape does not match the capture are left out with a warning."""
    T = len(capture)
    labels = capture.labels() or {}
    shapes = {
        "hand_pose": (T, hand.NUM_DOF),
        "object_pose": (T, 7),
        "fingertips_px": (T, 5, 2),
    }
    gt = GroundTruth(masks=(capture.path / "labels" / "mask").is_dir())
    for key, shape in shapes.items():
        if key in labels:
            if labels[key].shape == shape:
                setattr(gt, key, np.asarray(labels[key], float))
            else:
                log.warning("labels %s has shape %s, expected %s: not drawn", key, labels[key].shape, shape)
    if {"contact_frame", "contact_pos", "contact_force"} <= set(labels):
        gt.contact_frame = np.asarray(labels["contact_frame"], int)
        gt.contact_pos = np.asarray(labels["contact_pos"], float)
        gt.contact_force = np.asarray(labels["contact_force"], float)
    if gt.object_pose is not None:
        if true_mesh is not None and Path(true_mesh).is_file():
            gt.mesh = trimesh.load(true_mesh, force="mesh")
        else:
            log.warning("labels have object_pose but no true mesh was given: the true object is not drawn")
    if all(getattr(gt, k) is None for k in ("hand_pose", "object_pose", "fingertips_px", "contact_pos")):
        return None if not gt.masks else gt
    return gt


@dataclass
class _Source:
    name: str
    colour: tuple
    geom: dict | None  # _HandGeometry.compute of the hand poses, None without a hand
    hand_ok: np.ndarray | None  # (T,) frames with a finite hand pose
    object_pose: np.ndarray | None  # (T, 7)
    object_ok: np.ndarray | None
    mesh: trimesh.Trimesh | None


def _sources(trajectories, object_mesh, gt: GroundTruth | None, hand_geom: _HandGeometry) -> list[_Source]:
    """Ground truth first, then the methods in METHODS order (others after)."""
    out = []

    def add(name, hp, op, mesh):
        geom = ok_h = ok_o = None
        if hp is not None:
            ok_h = np.isfinite(hp).all(axis=1)
            geom = hand_geom.compute(np.where(ok_h[:, None], hp, 0.0))
        if op is not None:
            ok_o = np.isfinite(op).all(axis=1)
            q = op[:, 3:7]
            n = np.linalg.norm(np.where(ok_o[:, None], q, 1.0), axis=1, keepdims=True)
            op = np.where(ok_o[:, None], np.concatenate([op[:, :3], q / n], axis=1), 0.0)
            op[~ok_o, 3] = 1.0
        out.append(_Source(name, COLOURS.get(name, OTHER_COLOUR), geom, ok_h, op, ok_o, mesh))

    if gt is not None and (gt.hand_pose is not None or (gt.object_pose is not None and gt.mesh is not None)):
        add(GROUND_TRUTH, gt.hand_pose, gt.object_pose if gt.mesh is not None else None, gt.mesh)
    order = [m for m in METHODS if m in trajectories] + [m for m in trajectories if m not in METHODS]
    for m in order:
        add(m, trajectories[m]["hand_pose"], trajectories[m]["object_pose"], object_mesh)
    return out


# ------------------------------------------------------------------------------ column sending


def _indexes(frames: np.ndarray, fps: float) -> list:
    frames = np.asarray(frames, np.int64)
    return [rr.TimeColumn("frame", sequence=frames), rr.TimeColumn("time", duration=frames / fps)]


def _nbytes(v) -> int:
    if isinstance(v, (bytes, bytearray)):
        return len(v)
    if isinstance(v, list):
        return sum(_nbytes(x) for x in v)
    return int(np.asarray(v).nbytes)


class _Rows:
    """Per-frame rows of one entity, sent as chunks of at most CHUNK_BYTES / CHUNK_ROWS with
    ``rr.send_columns``. ``add(t, n, **fields)``: each field holds the row's n instances (a list
    of strips for line strips); n None: one instance per row (an image blob)."""

    def __init__(self, rec, entity: str, archetype, fps: float):
        self.rec, self.entity, self.archetype, self.fps = rec, entity, archetype, fps
        self._reset()

    def _reset(self):
        self.frames, self.counts, self.fields, self.nbytes = [], [], {}, 0

    def add(self, t: int, n: int | None = None, **fields) -> None:
        self.frames.append(int(t))
        self.counts.append(n)
        for k, v in fields.items():
            self.fields.setdefault(k, []).append(v)
            self.nbytes += _nbytes(v)
        if self.nbytes >= CHUNK_BYTES or len(self.frames) >= CHUNK_ROWS:
            self.flush()

    def flush(self) -> None:
        if not self.frames:
            return
        if self.counts[0] is None:
            cols = self.archetype.columns(**self.fields)
        else:
            merged = {}
            for k, rows in self.fields.items():
                if isinstance(rows[0], list):
                    merged[k] = [x for r in rows for x in r]
                else:
                    merged[k] = np.concatenate([np.asarray(r) for r in rows])
            cols = self.archetype.columns(**merged).partition(self.counts)
        self.rec.send_columns(self.entity, indexes=_indexes(self.frames, self.fps), columns=cols)
        self._reset()


def _send_fixed(rec, entity: str, archetype, frames: np.ndarray, fps: float, **fields) -> None:
    """Rows with the same number of instances each: fields (F, n, ...) per frame, in chunks."""
    frames = np.asarray(frames)
    if not len(frames):
        return
    n = next(iter(fields.values())).shape[1]
    row_bytes = sum(v[0].nbytes for v in fields.values())
    step = int(max(1, min(CHUNK_ROWS, CHUNK_BYTES // max(row_bytes, 1))))
    for i in range(0, len(frames), step):
        sl = slice(i, i + step)
        cols = archetype.columns(**{k: v[sl].reshape(-1, *v.shape[2:]) for k, v in fields.items()})
        rec.send_columns(
            entity, indexes=_indexes(frames[sl], fps), columns=cols.partition([n] * len(frames[sl]))
        )


def _radius_px(px: float):
    return rr.components.Radius.ui_points(px)


# ------------------------------------------------------------------------------------ blueprint


def blueprint(
    sources: list[str],
    plots: list[str],
    eye: tuple[np.ndarray, np.ndarray] | None,
    wrench: bool,
    torques: bool,
) -> rrb.Blueprint:
    """The recording's layout: 3-D view (framed by ``eye`` = (position, look target)), camera image
    with the projections, legend, and tabs of plots (``plots``: the SERIES that hold data, each
    one TimeSeriesView of plots/<series>/*; ``wrench``: the wrench plots)."""
    hidden = [s for s in sources if s in HIDDEN]
    names = ", ".join(f"{s.replace('_', ' ')}" for s in sources if s not in hidden)
    eye_controls = None
    if eye is not None:
        eye_controls = rrb.EyeControls3D(position=eye[0], look_target=eye[1], eye_up=[0.0, 0.0, 1.0])
    overrides3d = {f"/world/{s}": rrb.EntityBehavior(visible=False) for s in hidden}
    if torques:
        overrides3d["/world/hoic/wrench/torque"] = rrb.EntityBehavior(visible=False)
    view3d = rrb.Spatial3DView(
        origin="/world",
        contents=["+ /world/**", "- /world/camera/overlay/**"],
        name=f"3-D: {names}",
        eye_controls=eye_controls,
        overrides=overrides3d,
    )
    view2d = rrb.Spatial2DView(
        origin="/world/camera",
        contents=["+ /world/camera/**"],
        name="Camera image and projections",
        overrides={f"/world/camera/overlay/{s}": rrb.EntityBehavior(visible=False) for s in hidden},
    )
    legend = rrb.TextDocumentView(origin="/legend", name="Legend")
    tabs = []
    for tab, keys in PLOT_TABS.items():
        views = [rrb.TimeSeriesView(origin=f"/plots/{k}", name=PLOTS[k]) for k in keys if k in plots]
        if tab == "physics" and wrench:
            views.insert(
                0, rrb.TimeSeriesView(origin="/plots/wrench_force", name="Wrench |force| (N), resets x")
            )
            if torques:
                views.insert(
                    1, rrb.TimeSeriesView(origin="/plots/wrench_torque", name="Wrench |torque| (N m)")
                )
        if views:
            tabs.append(rrb.Grid(*views, grid_columns=2 if len(views) > 4 else 1, name=tab))
    others = [k for k in plots if not any(k in v for v in PLOT_TABS.values())]
    if others:
        tabs.append(
            rrb.Vertical(*[rrb.TimeSeriesView(origin=f"/plots/{k}", name=k) for k in others], name="other")
        )
    left = rrb.Vertical(view3d, rrb.Horizontal(view2d, legend, column_shares=[2, 1]), row_shares=[1, 1])
    root = rrb.Horizontal(left, rrb.Tabs(*tabs, active_tab=0), column_shares=[3, 2]) if tabs else left
    return rrb.Blueprint(
        root,
        rrb.TimePanel(timeline="time", state="expanded"),
        rrb.SelectionPanel(state="collapsed"),
        auto_views=False,
        auto_layout=False,
    )


def _eye(sources: list[_Source], world_from_camera: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """An eye position and look target that frame the hands and objects: the target is their median
    position, the eye on the line to the capture camera at three times their spread (>= 8 cm)."""
    pts = []
    for s in sources:
        if s.geom is not None:
            pts.append(s.geom["root"][s.hand_ok])
        if s.object_pose is not None:
            pts.append(s.object_pose[s.object_ok, :3])
    pts = np.concatenate(pts) if pts else np.zeros((0, 3))
    if not len(pts):
        return None
    centre = np.median(pts, axis=0)
    spread = max(0.08, float(np.percentile(np.linalg.norm(pts - centre, axis=1), 95)))
    cam = np.asarray(world_from_camera, float)[:3, 3]
    d = cam - centre
    d = d / max(np.linalg.norm(d), 1e-9)
    return centre + 3.0 * spread * d + np.array([0.0, 0.0, 0.5 * spread]), centre


# ------------------------------------------------------------------------------------- writing


@dataclass
class _Scales:
    force: float  # m/N
    torque: float  # m/(N m)

    @property
    def n_per_cm(self) -> float:
        return 0.01 / self.force

    @property
    def nm_per_cm(self) -> float:
        return 0.01 / self.torque


def _scales(force_scale, torque_scale, mass, gravity, mesh, trajectories) -> _Scales:
    weight = mass * gravity if mass else None
    size = 0.5 * float(np.max(mesh.extents)) if mesh is not None else 0.05
    if force_scale is None:
        if weight is None:  # no mass: the 95th percentile of the refined contact forces, 3 cm long
            f = trajectories.get("hoic", {}).get("contact_force")
            weight = (
                float(np.percentile(np.linalg.norm(f, axis=1), 95)) * WEIGHT_ARROW_CM / 3
                if f is not None and len(f)
                else 1.0
            )
        force_scale = 0.01 / nice_scale(weight / WEIGHT_ARROW_CM)
    if torque_scale is None:
        torque_scale = 0.01 / nice_scale((weight or 1.0) * size / WEIGHT_ARROW_CM)
    return _Scales(float(force_scale), float(torque_scale))


def _fmt(x: float) -> str:
    return f"{x:.3g}"


def _legend(
    name, sources, trajectories, scales: _Scales, mass, gravity, gt: GroundTruth | None, depth_cloud, stride
) -> str:
    lines = [
        f"## {name}",
        "",
        "**Colours** (3-D view, image, plots, video; toggle a source with its eye icon):",
        "",
    ]
    desc = {
        GROUND_TRUTH: "ground truth: labels' hand pose (wireframe), true mesh at the labelled object pose",
        "kinematic": "kinematic tracker",
        "heuristic": "heuristic physics (hidden at first)",
        "hoic": "hoic (refined in simulation)",
    }
    for s in sources:
        lines.append(f"- **{s}** ({_colour_name(s)}): {desc.get(s, s)}")
    if gt is not None and (gt.fingertips_px is not None or gt.masks):
        lines.append("- labels (white, on the image): fingertip annotations, visible-object mask outline")
    lines += ["", "**Forces** (arrows in the 3-D view, every force in N on the object):", ""]
    weight = (
        f"; the object's weight m g = {_fmt(mass * gravity)} N is {_fmt(mass * gravity / scales.n_per_cm)} cm"
        if mass
        else ""
    )
    lines.append(f"- scale: **1 cm = {_fmt(scales.n_per_cm)} N**{weight}")
    if "hoic" in trajectories:
        lines.append(
            "- hoic contact points and forces: yellow; at the centre of mass: "
            + ", ".join(f"{lab} ({_colour_word(c)})" for lab, c in WRENCH.values())
        )
    if gt is not None and gt.contact_pos is not None:
        lines.append("- ground-truth contacts (labels): cyan")
    lines.append(
        f"- torques: world/hoic/wrench/torque (hidden at first), **1 cm = {_fmt(scales.nm_per_cm)} N m**"
    )
    lines.append(
        "- magnitudes over time: tab physics, plot Wrench; a residual too small to see here is there"
    )
    resets = trajectories.get("hoic", {}).get("resets")
    if resets is not None:
        frames = np.flatnonzero(resets)
        lines += [
            "",
            f"**Resets**: {len(frames)} re-initialisations of the simulation (x in the wrench plot)",
        ]
        reasons = trajectories["hoic"].get("reset_reason")
        if reasons is not None and len(frames):
            kinds, counts = np.unique(np.asarray(reasons)[frames], return_counts=True)
            lines.append(", ".join(f"{k or 'unknown'}: {n}" for k, n in zip(kinds, counts, strict=True)))
        if len(frames):
            lines.append(
                "frames " + ", ".join(str(f) for f in frames[:30]) + (" ..." if len(frames) > 30 else "")
            )
    cloud = {
        "image": f"depth image (every {stride}th pixel), grey by depth",
        "rgb_points": f"coloured points (every {stride}th pixel)",
        "none": "not recorded",
    }[depth_cloud]
    lines += ["", f"**Depth**: {cloud}. Timelines: frame, time (s at the capture's frame rate)."]
    return "\n".join(lines) + "\n"


def _colour_name(source: str) -> str:
    return {GROUND_TRUTH: "green", "kinematic": "orange", "heuristic": "purple", "hoic": "blue"}.get(
        source, "grey"
    )


def _colour_word(c) -> str:
    return {(240, 240, 240): "white", (255, 60, 200): "magenta", (255, 40, 40): "red"}.get(tuple(c), str(c))


def _static(rec, capture, world_from_camera, sources, depth_cloud, stride, max_depth) -> None:
    intr = capture.intrinsics
    rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    T = np.asarray(world_from_camera, float)
    K = np.array(intr.K, float)
    Krr = K.copy()
    Krr[:2, 2] += 0.5  # rerun: pixel (0, 0) covers [0, 1]^2, OpenCV: centred on (0, 0)
    for path, Kp, res in (
        ("world/camera", Krr, [intr.width, intr.height]),
        (
            "world/depth_camera",
            stride_pinhole(K, stride),
            [len(range(0, intr.width, stride)), len(range(0, intr.height, stride))],
        ),
    ):
        if path == "world/depth_camera" and depth_cloud != "image":
            continue
        rec.log(path, rr.Transform3D(translation=T[:3, 3], mat3x3=T[:3, :3]), static=True)
        rec.log(
            path,
            rr.Pinhole(
                image_from_camera=Kp,
                resolution=res,
                camera_xyz=rr.ViewCoordinates.RDF,
                image_plane_distance=0.05,
            ),
            static=True,
        )
    if depth_cloud == "image":
        rec.log(
            "world/depth_camera/depth",
            rr.EncodedDepthImage.from_fields(
                meter=1000.0,
                colormap=rr.components.Colormap.Grayscale,
                depth_range=[0.0, 1000.0 * float(max_depth)],  # native units (mm)
                point_fill_ratio=0.3,
            ),
            static=True,
        )
    elif depth_cloud == "rgb_points":
        rec.log("world/depth_points", rr.Points3D.from_fields(radii=0.0015), static=True)
    for s in sources:
        wire = s.name == GROUND_TRUTH
        if s.geom is not None:
            g = s.geom
            rec.log(
                f"world/{s.name}/hand",
                rr.Capsules3D.from_fields(
                    radii=g["cap_radius"],
                    colors=s.colour,
                    fill_mode="majorwireframe" if wire else "solid",
                ),
                static=True,
            )
            rec.log(
                f"world/{s.name}/hand/palm",
                rr.Boxes3D.from_fields(
                    half_sizes=g["box_half"], colors=s.colour, fill_mode="majorwireframe" if wire else "solid"
                ),
                static=True,
            )
            ov = f"world/camera/overlay/{s.name}"
            rec.log(
                f"{ov}/skeleton",
                rr.LineStrips2D.from_fields(colors=s.colour, radii=_radius_px(1.5), draw_order=20.0),
                static=True,
            )
            rec.log(
                f"{ov}/fingertips",
                rr.Points2D.from_fields(colors=s.colour, radii=_radius_px(3.5), draw_order=21.0),
                static=True,
            )
        if s.object_pose is not None and s.mesh is not None:
            alpha = 90 if wire else 150
            rec.log(
                f"world/{s.name}/object/mesh",
                rr.Mesh3D(
                    vertex_positions=np.asarray(s.mesh.vertices, np.float32),
                    triangle_indices=np.asarray(s.mesh.faces, np.uint32),
                    vertex_normals=np.asarray(s.mesh.vertex_normals, np.float32),
                    albedo_factor=(*s.colour, alpha),
                ),
                static=True,
            )
            rec.log(
                f"world/camera/overlay/{s.name}/object",
                rr.LineStrips2D.from_fields(colors=s.colour, radii=_radius_px(1.2), draw_order=19.0),
                static=True,
            )


def _log_poses(rec, sources: list[_Source], fps: float) -> None:
    for s in sources:
        if s.geom is not None:
            g, frames = s.geom, np.flatnonzero(s.hand_ok)
            _send_fixed(
                rec,
                f"world/{s.name}/hand",
                rr.Capsules3D,
                frames,
                fps,
                lengths=g["cap_length"][frames],
                translations=g["cap_start"][frames],
                quaternions=_rr_quat(g["cap_quat"][frames]),
            )
            _send_fixed(
                rec,
                f"world/{s.name}/hand/palm",
                rr.Boxes3D,
                frames,
                fps,
                centers=g["box_centre"][frames],
                quaternions=_rr_quat(g["box_quat"][frames]),
            )
        if s.object_pose is not None:
            frames = np.flatnonzero(s.object_ok)
            p = s.object_pose[frames]
            _send_fixed(
                rec,
                f"world/{s.name}/object",
                rr.Transform3D,
                frames,
                fps,
                translation=p[:, None, :3],
                quaternion=_rr_quat(p[:, None, 3:7]),
            )


def _log_contacts(rec, name: str, frame, pos, force, T: int, fps: float, scales: _Scales) -> None:
    colour = CONTACT_COLOURS.get(name, (255, 255, 255))
    frame = np.asarray(frame, int)
    order = np.argsort(frame, kind="stable")
    frame, pos, force = frame[order], np.asarray(pos, float)[order], np.asarray(force, float)[order]
    counts = np.bincount(frame[(frame >= 0) & (frame < T)], minlength=T)
    sel = (frame >= 0) & (frame < T)
    pos, force = pos[sel], force[sel]
    path = f"world/{name}/contacts"
    rec.log(path, rr.Points3D.from_fields(colors=colour, radii=_radius_px(5.0)), static=True)
    rec.log(f"{path}/forces", rr.Arrows3D.from_fields(colors=colour, radii=_radius_px(1.5)), static=True)
    pts, arrows = _Rows(rec, path, rr.Points3D, fps), _Rows(rec, f"{path}/forces", rr.Arrows3D, fps)
    start = np.concatenate([[0], np.cumsum(counts)])
    for t in range(T):
        sl = slice(start[t], start[t + 1])
        pts.add(t, int(counts[t]), positions=pos[sl])
        arrows.add(t, int(counts[t]), origins=pos[sl], vectors=scales.force * force[sl])
    pts.flush()
    arrows.flush()


def _log_wrench(rec, traj: dict, com_local, T: int, fps: float, scales: _Scales, weight) -> tuple[bool, bool]:
    """Wrench arrows at the centre of mass and the wrench plots; returns (any force, any torque)."""
    p = traj["object_pose"]
    com = p[:, :3] + np.einsum("tij,j->ti", geometry.quat_to_mat(p[:, 3:7]), np.asarray(com_local, float))
    frames = np.arange(T)
    has_f = has_t = False
    top = 0.0
    for part, (label, colour) in WRENCH.items():
        for kind, scale in (("force", scales.force), ("torque", scales.torque)):
            key = f"{part}_{kind}"
            if key not in traj or np.shape(traj[key]) != (T, 3):
                continue
            v = np.nan_to_num(np.asarray(traj[key], float))
            path = f"world/hoic/wrench/{kind}/{part}"
            rec.log(path, rr.Arrows3D.from_fields(colors=colour, radii=_radius_px(3.0)), static=True)
            _send_fixed(rec, path, rr.Arrows3D, frames, fps, origins=com[:, None], vectors=scale * v[:, None])
            mag = np.linalg.norm(v, axis=1)
            plot = f"plots/wrench_{kind}/{part}"
            rec.log(plot, rr.SeriesLines(colors=[colour], names=[label], widths=[1.5]), static=True)
            rec.send_columns(plot, indexes=_indexes(frames, fps), columns=rr.Scalars.columns(scalars=mag))
            if kind == "force":
                has_f, top = True, max(top, float(np.max(mag)) if len(mag) else 0.0)
            else:
                has_t = True
    if has_f and weight:
        rec.log(
            "plots/wrench_force/weight",
            rr.SeriesLines(colors=[(130, 130, 130)], names=["weight m g"], widths=[1.0]),
            static=True,
        )
        ends = np.array([0, T - 1])
        rec.send_columns(
            "plots/wrench_force/weight",
            indexes=_indexes(ends, fps),
            columns=rr.Scalars.columns(scalars=[weight, weight]),
        )
        top = max(top, weight)
    resets = traj.get("resets")
    if has_f and resets is not None and np.any(resets):
        rf = np.flatnonzero(resets)
        rec.log(
            "plots/wrench_force/resets",
            rr.SeriesPoints(colors=[RESET_COLOUR], names=["reset"], markers=["cross"], marker_sizes=[6.0]),
            static=True,
        )
        rec.send_columns(
            "plots/wrench_force/resets",
            indexes=_indexes(rf, fps),
            columns=rr.Scalars.columns(scalars=np.full(len(rf), 1.05 * top if top > 0 else 1.0)),
        )
    return has_f, has_t


def _log_series(rec, series: dict[str, dict[str, np.ndarray]], T: int, fps: float) -> list[str]:
    """plots/<series>/<method> for every finite series; returns the series that hold data."""
    plotted = []
    order = [m for m in METHODS if m in series] + [m for m in series if m not in METHODS]
    for name in list(PLOTS) + sorted({k for v in series.values() for k in v} - set(PLOTS)):
        for method in order:
            values = np.asarray(series[method].get(name, []), float)
            if values.shape != (T,):
                continue
            frames = np.flatnonzero(np.isfinite(values))
            if not len(frames):
                continue
            path = f"plots/{name}/{method}"
            colour = COLOURS.get(method, OTHER_COLOUR)
            if name in BINARY_SERIES:
                style = rr.SeriesPoints(
                    colors=[colour], names=[method], markers=["circle"], marker_sizes=[2.0]
                )
            else:
                style = rr.SeriesLines(colors=[colour], names=[method], widths=[1.5])
            rec.log(path, style, static=True)
            rec.send_columns(
                path, indexes=_indexes(frames, fps), columns=rr.Scalars.columns(scalars=values[frames])
            )
            if name not in plotted:
                plotted.append(name)
    return plotted


# ---------------------------------------------------------------------------------------- video


class _Video:
    """The review video: one panel per method, side by side, written with OpenCV (module doc).

    Each panel shows ``crop`` (x0, y0, w, h: capture pixels, the image's aspect ratio) of the colour
    image, scaled to the panel size (the image's size, scaled down so that all panels fit in
    ``max_width``); ``to_panel`` maps capture pixels into it."""

    def __init__(
        self,
        path: Path,
        fps: float,
        width: int,
        height: int,
        panels: int,
        bitrate_kbps: int,
        max_width: int,
        crop: tuple[int, int, int, int] | None = None,
    ):
        self.path = Path(path)
        self.tmp = self.path.with_name(f".{self.path.stem}.tmp.mp4")
        scale = min(1.0, max_width / float(panels * width))
        self.pw = int(round(width * scale / 2)) * 2
        self.ph = int(round(height * scale / 2)) * 2
        self.crop = crop or (0, 0, width, height)
        self.zoom = np.array([self.pw / self.crop[2], self.ph / self.crop[3]])
        self.head = 32
        self.size = (self.pw * panels, self.ph + self.head)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        params = [cv2.VIDEOWRITER_PROP_BITRATE, int(bitrate_kbps) * 1000]
        self.writer = cv2.VideoWriter(
            str(self.tmp), cv2.CAP_FFMPEG, cv2.VideoWriter_fourcc(*"mp4v"), float(fps), self.size, params
        )
        if not self.writer.isOpened():
            raise RuntimeError(f"{self.path}: OpenCV could not open an mp4v video writer")
        self.frames = 0

    def base(self, image_rgb: np.ndarray) -> np.ndarray:
        """The crop of a colour frame at panel size, BGR."""
        x0, y0, w, h = self.crop
        sub = image_rgb[y0 : y0 + h, x0 : x0 + w]
        interp = cv2.INTER_AREA if w > self.pw else cv2.INTER_LINEAR
        return cv2.cvtColor(cv2.resize(sub, (self.pw, self.ph), interpolation=interp), cv2.COLOR_RGB2BGR)

    def to_panel(self, p):
        """Capture pixels (..., 2) (OpenCV: centres at integers) -> panel pixels; None stays None."""
        if p is None:
            return None
        if isinstance(p, list):
            return [self.to_panel(x) for x in p]
        return (np.asarray(p, float) - self.crop[:2] + 0.5) * self.zoom - 0.5

    def write(self, panels: list[np.ndarray], titles: list[tuple[str, tuple]]) -> None:
        """One video frame: BGR panels (ph, pw, 3) side by side under their (text, colour) titles."""
        frame = np.zeros((self.size[1], self.size[0], 3), np.uint8)
        for i, (p, (text, colour)) in enumerate(zip(panels, titles, strict=True)):
            frame[self.head :, i * self.pw : (i + 1) * self.pw] = p
            cv2.putText(
                frame,
                text,
                (i * self.pw + 8, self.head - 10),
                cv2.FONT_HERSHEY_SIMPLEX,
                0.55,
                _bgr(colour),
                1,
                cv2.LINE_AA,
            )
        self.writer.write(frame)
        self.frames += 1

    def close(self, keep: bool) -> None:
        self.writer.release()
        if keep:
            os.replace(self.tmp, self.path)
        else:
            self.tmp.unlink(missing_ok=True)


def video_crop(
    points_px: np.ndarray, width: int, height: int, margin: float = 0.1
) -> tuple[int, int, int, int]:
    """The part of the image the video shows: the box around the projected hands and objects
    (points (N, 2), NaN ignored; 1st-99th percentile), widened by ``margin`` (and 24 px) on each
    side, to the image's aspect ratio, at least a quarter of its width, inside the image."""
    p = points_px[np.isfinite(points_px).all(axis=1)]
    p = p[(p[:, 0] > -width) & (p[:, 0] < 2 * width) & (p[:, 1] > -height) & (p[:, 1] < 2 * height)]
    if len(p) < 2:
        return 0, 0, width, height
    lo, hi = np.percentile(p, 1, axis=0), np.percentile(p, 99, axis=0)
    size = (hi - lo) * (1 + 2 * margin) + 48.0
    w = max(size[0], size[1] * width / height, width / 4.0)
    w = int(min(width, np.ceil(w)))
    h = int(min(height, round(w * height / width)))
    cx, cy = (lo + hi) / 2
    x0 = int(np.clip(round(cx - w / 2), 0, width - w))
    y0 = int(np.clip(round(cy - h / 2), 0, height - h))
    return x0, y0, w, h


def _bgr(c) -> tuple:
    return (int(c[2]), int(c[1]), int(c[0]))


def _poly(img, pts: np.ndarray, colour, thickness: int, closed: bool) -> None:
    ok = np.isfinite(pts).all(axis=-1)
    if ok.sum() < 2:
        return
    lim = 4.0 * max(img.shape[:2])
    p = np.round(np.clip(pts[ok], -lim, lim) * 16).astype(np.int32)
    cv2.polylines(img, [p], closed, _bgr(colour), thickness, cv2.LINE_AA, 4)


def _dot(img, p, colour, r: int, filled: bool = True) -> None:
    if not np.isfinite(p).all() or np.abs(p).max() > 1e5:
        return
    c = (int(round(p[0] * 16)), int(round(p[1] * 16)))
    cv2.circle(img, c, r * 16, _bgr(colour), -1 if filled else 1, cv2.LINE_AA, 4)


def _panel(base, colour, skel, tips, outlines, label_tips, label_outlines, gt_outlines) -> np.ndarray:
    """A video panel (BGR, coordinates in its pixels) with one method's object outline, skeleton and
    fingertips, and the labels (white: mask outline, fingertip dots; without a mask the true
    object's outline in green)."""
    img = base
    white = COLOURS[LABELS]
    for o in label_outlines:
        _poly(img, o, white, 1, True)
    if not label_outlines:
        for o in gt_outlines:
            _poly(img, o, COLOURS[GROUND_TRUTH], 1, True)
    for o in outlines:
        _poly(img, o, colour, 2, True)
    if skel is not None:
        for chain in skel:
            _poly(img, chain, colour, 2, False)
        for p in tips:
            _dot(img, p, colour, 4)
    if label_tips is not None:
        for p in label_tips:
            _dot(img, p, white, 3)
            _dot(img, p, (0, 0, 0), 4, filled=False)
    return img


# ---------------------------------------------------------------------------------- the writer


def write_recording(
    out: str | os.PathLike,
    capture: Capture,
    trajectories: dict[str, dict[str, np.ndarray]],
    object_mesh: trimesh.Trimesh,
    world_from_camera: np.ndarray,
    com_local: np.ndarray,
    series: dict[str, dict[str, np.ndarray]] | None = None,
    *,
    ground_truth: GroundTruth | None = None,
    mass: float | None = None,
    gravity: float = 9.81,
    video: str | os.PathLike | None = None,
    point_stride: int = 8,
    max_depth: float = 1.5,
    jpeg_quality: int = 80,
    frame_stride: int = 1,
    force_scale: float | None = None,
    torque_scale: float | None = None,
    depth_cloud: str = "image",
    video_bitrate_kbps: int = 3000,
    video_max_width: int = 1920,
    video_crop_to_hand: bool = True,
) -> Path:
    """Write one capture's recording (see the module docstring) and, with ``video``, its review
    video, each atomically; returns the recording's path.

    Args:
        out: results/<obj>/<cap>.rrd.
        capture: the raw capture (colour, depth, intrinsics).
        trajectories: method -> trajectory dict (hand_pose (T, 26), object_pose (T, 7), extras).
        object_mesh: the reconstructed visual mesh (object frame).
        world_from_camera: (4, 4) the camera in the trajectories' world frame.
        com_local: (3,) centre of mass in the object frame (wrench arrows start there).
        series: method -> name -> (T,) per-frame metric values (NaN = undefined).
        ground_truth: the capture's labels (``ground_truth``), drawn when given.
        mass / gravity: the object's mass (kg) and |g| for the automatic arrow scales.
        video: results/<obj>/<cap>.mp4, or None for none.
        point_stride: keep every n-th depth pixel in each direction for the depth cloud.
        max_depth: metres; farther depth is left out.
        jpeg_quality: colour images are stored JPEG-compressed.
        frame_stride: log the images and depth every n-th frame (poses, overlays every frame).
        force_scale / torque_scale: arrow length per newton (m/N) and per newton metre (m/(N m));
            None: automatic (module docstring).
        depth_cloud: "image" (depth image, compact), "rgb_points" (coloured points) or "none".
        video_bitrate_kbps / video_max_width: the video's bit rate and largest width (panels are
            scaled down to fit).
        video_crop_to_hand: the video shows the part of the image where the hands and objects are
            (``video_crop``, the same for the whole video), zoomed to the panel size.
    """
    if depth_cloud not in DEPTH_CLOUDS:
        raise ValueError(f"depth_cloud must be one of {DEPTH_CLOUDS}, got {depth_cloud!r}")
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.stem}.tmp.rrd")
    T = len(capture)
    fps = float(capture.intrinsics.fps)
    intr = capture.intrinsics
    K = intr.K
    gt = ground_truth
    series = series or {}
    hand_geom = _HandGeometry()
    sources = _sources(trajectories, object_mesh, gt, hand_geom)
    scales = _scales(force_scale, torque_scale, mass, gravity, object_mesh, trajectories)
    name = f"{out.parent.name}/{out.stem}"
    plot_names = [
        k for k in PLOTS if any(np.isfinite(np.asarray(v.get(k, []), float)).any() for v in series.values())
    ]
    has_wrench = "hoic" in trajectories and any(f"{p}_force" in trajectories["hoic"] for p in WRENCH)
    has_torque = "hoic" in trajectories and any(f"{p}_torque" in trajectories["hoic"] for p in WRENCH)
    bp = blueprint(
        [s.name for s in sources], plot_names, _eye(sources, world_from_camera), has_wrench, has_torque
    )

    rec = rr.RecordingStream(APP_ID, recording_id=name, send_properties=False)
    rec.save(str(tmp), default_blueprint=bp)
    video_out = None
    ok = False
    try:
        rec.send_recording_name(name)
        _static(rec, capture, world_from_camera, sources, depth_cloud, point_stride, max_depth)
        rec.log(
            "legend",
            rr.TextDocument(
                _legend(
                    name,
                    [s.name for s in sources],
                    trajectories,
                    scales,
                    mass,
                    gravity,
                    gt,
                    depth_cloud,
                    point_stride,
                ),
                media_type=rr.MediaType.MARKDOWN,
            ),
            static=True,
        )
        _log_poses(rec, sources, fps)
        plotted = _log_series(rec, series, T, fps)
        if "hoic" in trajectories:
            traj = trajectories["hoic"]
            if {"contact_frame", "contact_pos"} <= set(traj):
                force = traj.get("contact_force", np.zeros_like(traj["contact_pos"]))
                _log_contacts(rec, "hoic", traj["contact_frame"], traj["contact_pos"], force, T, fps, scales)
            _log_wrench(rec, traj, com_local, T, fps, scales, mass * gravity if mass else None)
        if gt is not None and gt.contact_pos is not None:
            _log_contacts(
                rec, GROUND_TRUTH, gt.contact_frame, gt.contact_pos, gt.contact_force, T, fps, scales
            )
        log.info("%s: %d frames, sources %s, plots %s", name, T, [s.name for s in sources], plotted)

        # per-frame data: images, depth, projections (and the video frames)
        rows = {
            "image": _Rows(rec, "world/camera/image", rr.EncodedImage, fps),
            "depth": _Rows(rec, "world/depth_camera/depth", rr.EncodedDepthImage, fps),
            "points": _Rows(rec, "world/depth_points", rr.Points3D, fps),
        }
        proj = {}
        for s in sources:
            ov = f"world/camera/overlay/{s.name}"
            if s.geom is not None:
                rows[(s.name, "skeleton")] = _Rows(rec, f"{ov}/skeleton", rr.LineStrips2D, fps)
                rows[(s.name, "fingertips")] = _Rows(rec, f"{ov}/fingertips", rr.Points2D, fps)
                proj[s.name] = (
                    metrics.project_points(s.geom["skeleton"], K, world_from_camera),
                    metrics.project_points(s.geom["tips"], K, world_from_camera),
                )
            if s.object_pose is not None and s.mesh is not None:
                rows[(s.name, "object")] = _Rows(rec, f"{ov}/object", rr.LineStrips2D, fps)
        label_tips = gt.fingertips_px if gt is not None else None
        if label_tips is not None:
            rec.log(
                "world/camera/overlay/labels/fingertips",
                rr.Points2D.from_fields(colors=COLOURS[LABELS], radii=_radius_px(2.5), draw_order=30.0),
                static=True,
            )
            ok_t = np.isfinite(label_tips).all(axis=(1, 2))
            _send_fixed(
                rec,
                "world/camera/overlay/labels/fingertips",
                rr.Points2D,
                np.flatnonzero(ok_t),
                fps,
                positions=label_tips[ok_t] + 0.5,
            )
        if gt is not None and gt.masks:
            rec.log(
                "world/camera/overlay/labels/mask",
                rr.LineStrips2D.from_fields(colors=COLOURS[LABELS], radii=_radius_px(1.0), draw_order=18.0),
                static=True,
            )
            rows["mask"] = _Rows(rec, "world/camera/overlay/labels/mask", rr.LineStrips2D, fps)

        panel_methods = [m for m in METHODS if m in trajectories] or list(trajectories)
        if video is not None:
            crop = None
            if video_crop_to_hand:
                pts = [v[i].reshape(-1, 2) for v in proj.values() for i in (0, 1)]
                if label_tips is not None:
                    pts.append(label_tips.reshape(-1, 2))
                for s in sources:
                    if s.object_pose is not None and s.mesh is not None:
                        r = float(np.max(np.linalg.norm(s.mesh.vertices, axis=1)))
                        c = s.object_pose[s.object_ok, :3]
                        for d in np.vstack([np.zeros(3), r * np.eye(3), -r * np.eye(3)]):
                            pts.append(metrics.project_points(c + d, K, world_from_camera))
                crop = video_crop(np.concatenate(pts) if pts else np.zeros((0, 2)), intr.width, intr.height)
                log.info("video: image region x %d, y %d, %d x %d px", *crop)
            video_out = _Video(
                Path(video),
                fps,
                intr.width,
                intr.height,
                len(panel_methods),
                video_bitrate_kbps,
                video_max_width,
                crop,
            )
        by_name = {s.name: s for s in sources}
        t0 = last = time.time()
        for t in range(T):
            color = capture.color(t)
            if t % frame_stride == 0:
                ok_j, jpg = cv2.imencode(
                    ".jpg",
                    cv2.cvtColor(color, cv2.COLOR_RGB2BGR),
                    [cv2.IMWRITE_JPEG_QUALITY, int(jpeg_quality)],
                )
                if not ok_j:
                    raise RuntimeError(f"could not encode frame {t} as JPEG")
                rows["image"].add(t, blob=jpg.tobytes(), media_type="image/jpeg")
                if depth_cloud == "image":
                    rows["depth"].add(
                        t, blob=depth_png(capture.depth(t), point_stride, max_depth), media_type="image/png"
                    )
                elif depth_cloud == "rgb_points":
                    pts, cols = depth_points(
                        capture.depth(t), color, K, world_from_camera, point_stride, max_depth
                    )
                    rows["points"].add(t, len(pts), positions=pts, colors=cols)
            outlines = {}
            for s in sources:
                if s.geom is not None:
                    if s.hand_ok[t]:
                        skel, tips = proj[s.name][0][t], proj[s.name][1][t]
                        rows[(s.name, "skeleton")].add(t, len(skel), strips=[c + 0.5 for c in skel])
                        ok_tip = np.isfinite(tips).all(axis=1)
                        rows[(s.name, "fingertips")].add(t, int(ok_tip.sum()), positions=tips[ok_tip] + 0.5)
                    else:
                        rows[(s.name, "skeleton")].add(t, 0, strips=[])
                        rows[(s.name, "fingertips")].add(t, 0, positions=np.zeros((0, 2)))
                if (s.name, "object") in rows:
                    o = []
                    if s.object_ok[t]:
                        p = s.object_pose[t]
                        v = np.asarray(s.mesh.vertices) @ geometry.quat_to_mat(p[3:7]).T + p[:3]
                        px = metrics.project_points(v, K, world_from_camera)
                        o = outline_px(px[np.asarray(s.mesh.faces)], intr.width, intr.height)
                    outlines[s.name] = o
                    rows[(s.name, "object")].add(t, len(o), strips=[np.vstack([c, c[:1]]) + 0.5 for c in o])
            mask_o = []
            if "mask" in rows:
                m = capture.object_mask(t)
                mask_o = mask_outline(m) if m is not None else []
                rows["mask"].add(t, len(mask_o), strips=[np.vstack([c, c[:1]]) + 0.5 for c in mask_o])
            if video_out is not None:
                panels, titles = [], []
                for mth in panel_methods:
                    s = by_name[mth]
                    skel = tips = None
                    if s.geom is not None and s.hand_ok[t]:
                        skel, tips = proj[mth][0][t], proj[mth][1][t]
                    lt = label_tips[t] if label_tips is not None else None
                    v = video_out.to_panel
                    base = video_out.base(color)
                    gt_o = v(outlines.get(GROUND_TRUTH, []))
                    own = v(outlines.get(mth, []))
                    panels.append(_panel(base, s.colour, v(skel), v(tips), own, v(lt), v(mask_o), gt_o))
                    titles.append((_title(mth, series.get(mth, {}), t, fps), s.colour))
                video_out.write(panels, titles)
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
        for r in rows.values():
            r.flush()
        rec.flush()
        rec.disconnect()
        ok = True
    finally:
        if not ok:
            rec.disconnect()
            tmp.unlink(missing_ok=True)
        if video_out is not None:
            video_out.close(keep=ok)
    os.replace(tmp, out)
    log.info(
        "wrote %s (%.1f MB)%s",
        out,
        out.stat().st_size / 1e6,
        f" and {video} ({Path(video).stat().st_size / 1e6:.1f} MB)" if video else "",
    )
    return out


def _title(method: str, series: dict, t: int, fps: float) -> str:
    parts = [method]
    ape = series.get("ape_px")
    if ape is not None and np.isfinite(ape[t]):
        parts.append(f"APE {ape[t]:.1f} px")
    iou = series.get("obj_iou")
    if iou is not None and np.isfinite(iou[t]):
        parts.append(f"IoU {100 * iou[t]:.0f}%")
    parts.append(f"{t / fps:.2f} s #{t}")
    return "   ".join(parts)


# ----------------------------------------------------------------------------------- read back


def recording_entities(path: str | os.PathLike) -> dict[str, int]:
    """Read an .rrd back (rerun's RrdReader): entity path -> number of logged rows."""
    counts: dict[str, int] = {}
    for chunk in rr.chunk.RrdReader(str(path)).stream():
        counts[chunk.entity_path] = counts.get(chunk.entity_path, 0) + chunk.num_rows
    return counts


def recording_timelines(path: str | os.PathLike) -> tuple[set[str], int]:
    """The timelines of a recording's chunks and the number of chunks."""
    names: set[str] = set()
    n = 0
    for chunk in rr.chunk.RrdReader(str(path)).stream():
        names.update(chunk.timeline_names)
        n += 1
    return names, n


def recording_blueprint(path: str | os.PathLike) -> dict:
    """The blueprint stored in an .rrd: {"views": [{"class", "name", "origin", "contents"}, ...],
    "timeline": the time panel's timeline, "hidden": entity paths made invisible in some view,
    "eye": whether a 3-D view has eye controls}."""
    reader = rr.chunk.RrdReader(str(path))
    views: dict[str, dict] = {}
    out = {"views": [], "timeline": None, "hidden": [], "eye": False}
    stores = reader.blueprints()
    if not stores:
        return out
    for chunk in reader.stream(store=stores[0]):
        e = chunk.entity_path
        row = {k: v[-1] if v else None for k, v in chunk.to_record_batch().to_pydict().items()}
        m = re.match(r"^/view/([0-9a-f-]+)(/.*)?$", e)
        if m:
            v = views.setdefault(m.group(1), {"class": None, "name": None, "origin": None, "contents": []})
            rest = m.group(2) or ""
            if rest == "":
                v["class"] = _first(row.get("ViewBlueprint:class_identifier"))
                v["name"] = _first(row.get("ViewBlueprint:display_name"))
                v["origin"] = _first(row.get("ViewBlueprint:space_origin"))
            elif rest == "/ViewContents":
                v["contents"] = list(row.get("ViewContents:query") or [])
            elif "/overrides/" in rest and row.get("EntityBehavior:visible") == [False]:
                out["hidden"].append(rest.split("/overrides", 1)[1].rsplit("/", 1)[0])
            elif rest.startswith("/EyeControls3D"):
                out["eye"] = True
        elif e == "/time_panel" and "TimePanelBlueprint:timeline" in row:
            out["timeline"] = _first(row["TimePanelBlueprint:timeline"])
    out["views"] = list(views.values())
    return out


def _first(v):
    return v[0] if isinstance(v, list) and v else v


# ----------------------------------------------------------------------------------- the stage


def record_file(
    out: str | os.PathLike,
    capture_dir: str | os.PathLike,
    kinematic: str | os.PathLike,
    refined: str | os.PathLike | None,
    object_dir: str | os.PathLike,
    evaluations: dict[str, str | os.PathLike] | None = None,
    *,
    heuristic: str | os.PathLike | None = None,
    true_mesh: str | os.PathLike | None = None,
    video: str | os.PathLike | None = None,
    **record_cfg,
) -> Path:
    """Snakemake stage: the recording (and with ``video`` the review video) of one capture.

    ``evaluations``: method -> evaluation npz (``hoic.eval.evaluate.evaluate_file`` output) whose
    per-frame series become the plots. ``heuristic``: the heuristic trajectory, a third method.
    ``true_mesh``: the object's true mesh (raw/<obj>/mesh.obj), drawn at the labels' object pose.
    ``record_cfg``: config.yaml's ``record``.
    """
    import mujoco

    from hoic.eval.evaluate import SERIES, capture_camera, load_trajectory

    capture = Capture.open(capture_dir)
    T = len(capture)
    trajectories = {"kinematic": load_trajectory(kinematic, T)}  # with its world_from_camera
    if heuristic is not None:
        trajectories["heuristic"] = load_trajectory(heuristic, T)
    if refined is not None:
        trajectories["hoic"] = load_trajectory(refined, T)
    _, wfc = capture_camera(capture, trajectories["kinematic"])
    object_dir = Path(object_dir)
    mesh = trimesh.load(object_dir / "mesh.obj", force="mesh")
    model = mujoco.MjModel.from_xml_path(str(object_dir / "object.xml"))
    body = model.body(OBJECT_BODY)
    series = {}
    for method, path in (evaluations or {}).items():
        with np.load(path) as z:
            series[method] = {k: z[k] for k in SERIES if k in z.files}
    return write_recording(
        out,
        capture,
        trajectories,
        mesh,
        wfc,
        body.ipos.copy(),
        series,
        ground_truth=ground_truth(capture, true_mesh),
        mass=float(body.mass[0]) if np.ndim(body.mass) else float(body.mass),
        gravity=float(np.linalg.norm(model.opt.gravity)) or 9.81,
        video=video,
        **record_cfg,
    )


def run_summary(results: str | os.PathLike = "results", logs: list | None = None) -> str:
    """What a pipeline run made (Snakefile ``onsuccess``): for every results/<obj>/metrics.md
    written since the run started (the start time is in the name of Snakemake's log file in
    ``logs``; without one, every object), its table and the paths of the recordings and videos."""
    since = None
    for f in logs or []:
        m = re.match(r"^(\d{4}-\d\d-\d\dT\d{6}\.\d+)\.snakemake\.log$", Path(f).name)
        if m:
            since = datetime.datetime.strptime(m.group(1), "%Y-%m-%dT%H%M%S.%f").timestamp()
    parts = []
    for md in sorted(Path(results).glob("*/metrics.md")):
        made = [md, *md.parent.glob("*.rrd"), *md.parent.glob("*.mp4")]
        if since is not None and not any(p.stat().st_mtime >= since - 1 for p in made):
            continue
        table = md.read_text().split("\nPer capture:", 1)[0].rstrip()
        lines = [table, "", "Recordings (rerun <file>) and videos:"]
        for p in sorted(md.parent.glob("*.rrd")) + sorted(md.parent.glob("*.mp4")):
            lines.append(f"  {p}  ({p.stat().st_size / 1e6:.1f} MB)")
        parts.append("\n".join(lines))
    return "\n\n".join(parts) if parts else "(no metrics tables made by this run)"


# -------------------------------------------------------------------------------------- preview


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def preview(
    rrd: str | os.PathLike,
    out_dir: str | os.PathLike,
    frames: list[int],
    *,
    views: bool = False,
    settle_s: float = 2.0,
    timeout_s: float = 60.0,
) -> list[Path]:
    """PNG screenshots of the rerun viewer showing ``rrd`` at ``frames`` (timeline ``frame``):
    <out_dir>/<stem>_<frame>.png, with ``views`` also one per view (<stem>_<frame>_<view>.png).

    Runs the viewer that comes with rerun-sdk headless (rerun.experimental.ViewerClient); it needs
    a Vulkan driver, on a machine without a GPU Mesa's software one (Debian/Ubuntu:
    ``apt-get install mesa-vulkan-drivers libvulkan1``). Problems the views report are logged."""
    from rerun.experimental import ViewerClient

    rrd = Path(rrd).resolve()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    viewer = ViewerClient.spawn(headless=True, port=_free_port(), hide_welcome_screen=True)
    written = []
    try:
        viewer.open(str(rrd))
        t_end = time.time() + timeout_s
        while True:
            state = viewer.get_state()
            if not state.loading and state.recordings and state.recordings[0].timelines:
                break
            if time.time() > t_end:
                raise TimeoutError(f"{rrd}: the viewer did not load it in {timeout_s:.0f} s")
            time.sleep(0.5)
        # the whole viewer at every frame first: a view that cannot be captured (one in a tab not
        # shown) leaves a notification on screen for a while
        for shot_views in (False, True) if views else (False,):
            for f in frames:
                viewer.set_time("frame", sequence=int(f), play_state="paused")
                time.sleep(settle_s)  # the viewer fetches the chunks for the new time
                viewer.take_screenshot(max_size=64)  # one paint with the data before the real one
                if not shot_views:
                    target = out_dir / f"{rrd.stem}_{int(f):06d}.png"
                    target.write_bytes(viewer.take_screenshot())
                    written.append(target)
                    continue
                for v in viewer.get_state().views:
                    slug = re.sub(r"[^A-Za-z0-9]+", "_", v.name).strip("_")[:40] or v.view_id[:8]
                    target = out_dir / f"{rrd.stem}_{int(f):06d}_{slug}.png"
                    try:
                        target.write_bytes(viewer.take_screenshot(v.view_id))
                    except ConnectionError:  # a view in a tab that is not shown has nothing to paint
                        continue
                    written.append(target)
        for v in viewer.get_state().views:
            for r in v.reports:
                log.warning("view %r: %s: %s %s", v.name, r.severity, r.summary, r.details or "")
    finally:
        viewer.quit()
    return written
