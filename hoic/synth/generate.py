"""``hoic synth``: one synthetic RGBD capture of a demo object, with ground truth.

    generate_capture(raw/<obj>, <cap>, seconds, seed, **config["synth"]) -> stats

1. The object model for the simulator: raw/<obj>/mesh.obj -> CoACD parts (no inward offset:
   the simulated object *is* the mesh) -> MJCF with the mass of raw/<obj>/object.yaml.
2. Takes are simulated (``take.py``, ``programs.py``) until one passes the rejection rules; each
   attempt draws its own random stream from the seed (numpy SeedSequence of the seed, the object
   and the capture name, then one child per attempt), so the result is a pure function of the
   config and the seed.
3. The accepted take is re-posed frame by frame and rendered (``render.py``) through the sensor
   model (``sensor.py``); ground truth goes to labels/ in the format of ``hoic.capture``.
4. Everything is written into a hidden sibling folder raw/<obj>/.<cap>.XXXXXXXX/ (the
   simulator's object model too, nothing in the system's temporary folder) whose capture/
   replaces raw/<obj>/<cap>/ at the end (intrinsics.json last); the folder is removed on the
   way out, and one that a killed run left is removed by the next run of the capture. A
   capture folder that holds files but no labels/synth.json was not made by this generator and
   is never touched.
"""

from __future__ import annotations

import contextlib
import logging
import os
import re
import shutil
import signal
import sys
import tempfile
import threading
import time
import zlib
from pathlib import Path

import cv2
import mujoco
import numpy as np
import trimesh

import hoic
from hoic import atomic
from hoic.camera import camera_intrinsics, project
from hoic.capture import CaptureError, load_object_yaml, save_npz, write_json, write_png
from hoic.geometry import quat_to_mat, rotvec_to_mat
from hoic.hand import kinematics
from hoic.object import model as object_model
from hoic.synth import mesh_grasps, programs
from hoic.synth import sensor as sensor_mod
from hoic.synth.grasp_ik import GraspIK
from hoic.synth.grasps import REST_ROTATION
from hoic.synth.programs import Context, object_rest_pose, start_pose
from hoic.synth.render import CameraRenderer
from hoic.synth.scene import Appearance, build_scene
from hoic.synth.take import REJECT_REASONS, Rejected, Take

log = logging.getLogger(__name__)

GENERATOR = "hoic.synth"
GENERATOR_VERSION = 1
SYNTH_JSON = Path("labels") / "synth.json"


def check_overwrite(out: Path) -> None:
    """Refuse to replace a capture folder this generator did not make (non-empty, no synth.json)."""
    if out.is_dir() and any(out.iterdir()) and not (out / SYNTH_JSON).is_file():
        raise CaptureError(
            [
                f"{out}: exists and was not made by hoic synth (no {SYNTH_JSON}); refusing to overwrite it. "
                "Move it away or give the synthetic capture another name."
            ]
        )


def capture_seed(seed: int, obj: str, capture: str) -> np.random.SeedSequence:
    return np.random.SeedSequence([int(seed), zlib.crc32(obj.encode()), zlib.crc32(capture.encode())])


def sample_appearance(rng: np.random.Generator, meta: dict) -> Appearance:
    hints = meta["color_hints"]

    def jitter(rgb, s):
        return tuple(float(np.clip(c / 255 * rng.uniform(1 - s, 1 + s), 0, 1)) for c in rgb)

    wood = np.array([0.62, 0.48, 0.34]) * rng.uniform(0.75, 1.15)
    grey = rng.uniform(0.55, 0.85)
    return Appearance(
        hand_rgb=jitter(hints["hand_rgb"], 0.05),
        object_rgb=jitter(hints["object_rgb"], 0.04),
        sleeve_rgb=tuple(float(x) for x in rng.uniform(0.04, 0.14, 3)),
        table_rgb=tuple(float(x) for x in np.clip(wood, 0, 1)),
        wall_rgb=(grey, grey * rng.uniform(0.95, 1.02), grey * rng.uniform(0.92, 1.0)),
        light_dir=(
            float(rng.uniform(-0.5, 0.5)),
            float(rng.uniform(-0.7, -0.1)),
            -1.0,
        ),  # from above the camera
        texture_seed=int(rng.integers(2**31)),
    )


# A mesh-file object's CoACD (``mesh_file``): on a copy decimated to COACD_FACES when the mesh has
# more (a repaired mesh file has up to hoic.synth.mesh_input.MAX_FACES = 20000: CoACD took 148 s on
# the mug's, 36 s on a 4000-face copy), with the shallower tree search of the object stage's first
# fallback (COACD_SEARCH: CoACD's default search ran over 5 minutes on the noisy box scan's 4000-face
# copy, and over 100 s on a 1000-face one, without finishing; this one took 80 s). A convex mesh is
# decomposed too: its hull alone, capped to 48 vertices, let the sphere sink 3 mm into the table. The
# demo shapes are decomposed as they always were.
COACD_FACES = 4000
COACD_SEARCH = {"mcts_iterations": 30, "mcts_nodes": 10, "mcts_max_depth": 2, "resolution": 500}


def build_object_model(
    mesh: trimesh.Trimesh, meta: dict, out: Path, coacd_threshold: float, mesh_file: bool = False
) -> None:
    kw = dict(coacd_faces=COACD_FACES, coacd_options=COACD_SEARCH) if mesh_file else {}
    parts = object_model.convex_parts(mesh, threshold=coacd_threshold, shrink_mm=0.0, seed=0, **kw)
    object_model.write_object_model(
        out, meta["name"], mesh, parts, mass=meta.get("mass"), density=meta.get("density")
    )


@contextlib.contextmanager
def _sigterm_as_exit():
    """Snakemake and schedulers stop jobs with SIGTERM: turn it into SystemExit so that the
    temporary capture folder is removed on the way out."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


def generate_capture(
    obj_dir: str | os.PathLike,
    capture: str,
    seconds: float | None = None,
    seed: int = 0,
    *,
    objects: dict,
    captures: dict,
    camera: dict,
    fps: float,
    substeps: int,
    color_format: str,
    jpeg_quality: int,
    max_attempts: int,
    max_penetration_mm: float,
    view_margin_px: float,
    coacd_threshold: float,
    gains: dict,
    contact: dict,
    skin: dict,
    motion: dict,
    sensor: dict,
) -> dict:
    """Simulate, render and write raw/<obj>/<capture>/. Returns stats (frames, attempts,
    rejections per reason, seconds spent simulating and rendering)."""
    obj_dir = Path(obj_dir)
    name = obj_dir.name
    if name not in objects:
        raise CaptureError(
            [f"{obj_dir}: {name!r} is not a demo object (config synth.objects: {', '.join(objects)})"]
        )
    if seconds is None and capture not in captures:
        raise CaptureError(
            [f"{obj_dir / capture}: no duration given and {capture!r} is not in synth.captures"]
        )
    seconds = float(captures[capture] if seconds is None else seconds)
    out = obj_dir / capture
    check_overwrite(out)
    meta = load_object_yaml(obj_dir)
    mesh_path = obj_dir / meta.get("mesh", "mesh.obj")
    if not mesh_path.is_file():
        raise CaptureError([f"{mesh_path}: missing (the demo_mesh rule makes it)"])
    mesh = trimesh.load(mesh_path, force="mesh")
    shape = objects[name].get("shape")  # None: a mesh-file object (hoic/synth/mesh_grasps.py)
    cfg_used = {k: v for k, v in locals().items() if k in _CONFIG_KEYS}
    intr = camera_intrinsics(camera, fps)
    n_frames = int(round(seconds * fps))
    stats = {"frames": n_frames, "attempts": 0, **{f"rejected_{r}": 0 for r in REJECT_REASONS}}
    with _sigterm_as_exit():
        remove_leftovers(obj_dir, capture)
        # one temporary folder beside the output (a killed run's is removed by the next run):
        # the simulator's object model in object/, the capture being written in capture/
        work = Path(tempfile.mkdtemp(prefix=f".{capture}.", dir=obj_dir))
        try:
            build_object_model(mesh, meta, work / "object", coacd_threshold, mesh_file=shape is None)
            sim = simulate_take(
                work / "object",
                mesh,
                meta,
                shape,
                intr,
                seconds,
                capture_seed(seed, name, capture),
                stats,
                max_attempts=max_attempts,
                substeps=substeps,
                max_penetration_mm=max_penetration_mm,
                view_margin_px=view_margin_px,
                gains=gains,
                contact=contact,
                skin=skin,
                motion=motion,
                label=f"{name}/{capture}",
            )
            take, ctx, app, render_seed = sim
            tmp = work / "capture"
            tmp.mkdir()  # an ordinary folder (the umask's permissions), renamed into place
            t1 = time.perf_counter()
            _write_frames(
                tmp,
                take,
                intr,
                np.random.default_rng(render_seed),
                color_format,
                jpeg_quality,
                sensor,
                f"{name}/{capture}",
            )
            stats["render_s"] = time.perf_counter() - t1
            labels = take.arrays()
            labels["fingertips_px"] = project(labels["fingertips_3d"], intr)
            save_npz(tmp / "labels" / "labels.npz", **labels)
            write_json(
                tmp / SYNTH_JSON,
                {
                    "generator": GENERATOR,
                    "version": GENERATOR_VERSION,
                    "hoic_version": hoic.__version__,
                    "object": name,
                    "shape": shape,
                    "capture": capture,
                    "seed": int(seed),
                    "segment_attempts": stats["attempts"],
                    "rejections": {r: stats[f"rejected_{r}"] for r in REJECT_REASONS},
                    "seconds": seconds,
                    "frames": n_frames,
                    "program": ctx.log,
                    "appearance": {k: v for k, v in app.__dict__.items()},
                    "config": cfg_used,
                },
            )
            write_json(tmp / "intrinsics.json", intr.to_json())  # last: the Snakemake target
            _replace_dir(tmp, out)
        finally:
            shutil.rmtree(work, ignore_errors=True)
    return stats


_CONFIG_KEYS = (
    "objects",
    "captures",
    "camera",
    "fps",
    "substeps",
    "color_format",
    "jpeg_quality",
    "max_attempts",
    "max_penetration_mm",
    "view_margin_px",
    "coacd_threshold",
    "gains",
    "contact",
    "skin",
    "motion",
    "sensor",
)


def simulate_take(
    object_model_dir: Path,
    mesh: trimesh.Trimesh,
    meta: dict,
    shape: str | None,
    intr,
    seconds: float,
    seq: np.random.SeedSequence,
    stats: dict,
    *,
    max_attempts: int,
    substeps: int,
    max_penetration_mm: float,
    view_margin_px: float,
    gains: dict,
    contact: dict,
    skin: dict,
    motion: dict,
    label: str = "",
) -> tuple[Take, Context, Appearance, np.random.SeedSequence]:
    """Simulate a take that passes the rejection rules.

    The take is built segment by segment: the protocol's first second, then grasp cycles, then
    a rest. Each segment starts from a snapshot of the simulation; a segment that breaks a rule
    (``take.Rejected``) is rewound and regenerated with the next random sub-stream, at most
    ``max_attempts`` times (a start that cannot be made valid regenerates the whole take). The
    random streams are children of ``seq`` in a fixed order, so the take is a pure function of
    the seed. Updates ``stats``: attempts (segments tried), rejected_<reason>, simulate_s.
    Returns the take, its program context, its appearance and the sensor-noise seed sequence.
    """
    n_frames = int(round(seconds * intr.fps))
    t0 = time.perf_counter()
    scene_seq, render_seq, segment_seq = seq.spawn(3)
    rng = np.random.default_rng(scene_seq)
    app = sample_appearance(rng, meta)
    scene = build_scene(object_model_dir, intr, app, gains, skin)
    _set_contact(scene, **contact)
    take = Take(scene, intr, intr.fps, substeps, max_penetration_mm * 1e-3, view_margin_px)
    take.set_object_vertices(np.asarray(mesh.vertices))
    ctx = Context(
        take,
        GraspIK(mesh, np.array([0, 0, 1.0, 0])),
        shape,
        np.asarray(mesh.extents),
        REST_ROTATION[shape] if shape is not None else mesh_grasps.rest_rotation(mesh),
        float(scene.model.body_mass[scene.object_body]),
        rng,
        {**motion, "finger_kp": gains["finger_kp"]},
        # the antipodal planner for a mesh file, and for a demo shape when motion.grasps says so
        mesh_grasps=mesh_grasps.MeshGrasps(mesh) if shape is None or motion["grasps"] == "planner" else None,
    )
    streams = iter(segment_seq.spawn(10_000))

    def attempt(make_program, what: str, required: bool = True) -> bool:
        for k in range(max_attempts):
            snap, n_log = take.snapshot(), len(ctx.log)
            ctx.rng = np.random.default_rng(next(streams))
            stats["attempts"] += 1
            try:
                take.run(make_program(), n_frames - take.frame, until_done=True)
                return True
            except Rejected as e:
                stats[f"rejected_{e.reason}"] += 1
                during = ctx.log[-1]["name"] if len(ctx.log) > n_log else "planning"
                log.info(
                    "%s: %s attempt %d rejected during %s (%s); regenerating with the next sub-seed",
                    label,
                    what,
                    k + 1,
                    during,
                    e,
                )
                take.restore(snap)
                del ctx.log[n_log:]
        if required:
            raise RuntimeError(f"{label}: no valid {what} in {max_attempts} attempts ({stats})")
        log.warning("%s: no valid %s in %d attempts", label, what, max_attempts)
        return False

    def start():
        ctx.log.clear()
        obj_pose = _initial_object_pose(ctx, mesh, ctx.rng, intr.world_from_camera)
        take.reset(_initial_hand_pose(ctx, obj_pose, intr, mesh), obj_pose)
        yield from programs.protocol(ctx)

    attempt(start, "start")
    kinds = ("power", "precision")
    first = int(ctx.rng.integers(2))
    n = 0
    while take.frame < n_frames and seconds - take.t > programs.CYCLE_SECONDS:
        # power and precision alternate; when one kind keeps failing the other is tried, and
        # when both do the take ends in a rest (still valid, just fewer cycles)
        order = (kinds[(first + n) % 2], kinds[(first + n + 1) % 2])
        if not any(
            attempt(lambda k=k: programs.cycle(ctx, k, seconds), f"{k} cycle {n + 1}", required=False)
            for k in order
        ):
            break
        n += 1
    if take.frame < n_frames:
        take.run(programs.rest(ctx), n_frames - take.frame)
    stats["simulate_s"] = time.perf_counter() - t0
    log.info(
        "%s: %.1f s simulated in %.1f s (%d segment attempts, %d rejected)",
        label,
        seconds,
        stats["simulate_s"],
        stats["attempts"],
        sum(v for k, v in stats.items() if k.startswith("rejected_")),
    )
    return take, ctx, app, render_seq


def _set_contact(scene, solref: list, solimp: list, condim: int, torsion: float) -> None:
    """Contact softness of every geom; the object's parts get a soft-finger contact (condim 4):
    torsional friction ``torsion`` (m) stands for the finger pad's contact patch, the resistance
    the paper's surface contact model (5 points over 2.5 mm) gives a contact against twisting."""
    m = scene.model
    m.geom_solref[:] = solref
    m.geom_solimp[:, :3] = solimp
    m.geom_condim[scene.object_geoms] = condim
    m.geom_friction[scene.object_geoms, 1] = torsion


def _initial_object_pose(
    ctx: Context, mesh: trimesh.Trimesh, rng: np.random.Generator, world_from_camera: np.ndarray
) -> np.ndarray:
    """Resting on the table near the centre. A demo shape: its thin/long axis roughly along the
    view. A mesh-file object: its widest side to the camera (``widest_view_yaw``), as a person
    shows an object, so that a part off its main body (a mug's handle) is in view, not behind it:
    a part never seen is never reconstructed, and the turn it decides is then unobservable."""
    jitter = rng.uniform(-0.5, 0.5)  # the draws in the demo shapes' order: their captures stay as they were
    flip = np.pi if rng.random() < 0.5 else 0.0
    xy = rng.uniform([-0.09, -0.03], [-0.05, 0.03])  # left of centre: the hand starts on the right
    yaw = jitter + flip
    if ctx.shape is None:
        v = np.asarray(mesh.vertices)
        half_height = 0.5 * float(np.ptp(v @ ctx.rest_rotation[2]))
        to_eye = world_from_camera[:3, 3] - np.array([xy[0], xy[1], half_height])
        yaw = widest_view_yaw(ctx.rest_rotation, v, to_eye) + 0.6 * jitter + flip
    return object_rest_pose(ctx.rest_rotation, np.asarray(mesh.vertices), xy, yaw)


def widest_view_yaw(
    rest_rotation: np.ndarray, vertices: np.ndarray, to_eye: np.ndarray, n: int = 36
) -> float:
    """The yaw in [0, pi) at which the resting object's silhouette seen along ``to_eye`` (object to
    camera, world) is largest: the area of the convex hull of its vertices projected onto the plane
    normal to the view (orthographic; a yaw and that yaw + pi give mirrored silhouettes)."""
    from scipy.spatial import ConvexHull

    d = np.asarray(to_eye, float) / np.linalg.norm(to_eye)
    u = np.cross([0.0, 0.0, 1.0], d)
    u /= np.linalg.norm(u)
    basis = np.stack([u, np.cross(d, u)], axis=1)  # (3, 2): image plane axes
    yaws = np.arange(n) * np.pi / n
    R = [rotvec_to_mat(np.array([0.0, 0.0, y])) @ rest_rotation for y in yaws]
    areas = [ConvexHull(vertices @ r.T @ basis).volume for r in R]  # a 2-D hull's volume is its area
    return float(yaws[int(np.argmax(areas))])


def _initial_hand_pose(ctx: Context, obj_pose: np.ndarray, intr, mesh: trimesh.Trimesh) -> np.ndarray:
    """The protocol's start pose, resampled until hand and object are in view and every hand
    surface point is at least 10 cm from the object's surface."""
    kin = kinematics()
    surf = trimesh.sample.sample_surface(mesh, 600, seed=0)[0] @ quat_to_mat(obj_pose[3:]).T + obj_pose[:3]
    corners = ctx.take._vertices @ quat_to_mat(obj_pose[3:]).T + obj_pose[:3]
    s = np.linspace(0.0, 1.0, 5)[None, :, None]
    for _ in range(100):
        q = start_pose(ctx)
        fk = kin.forward(q)
        a, b, r = kin.capsules_world(fk)
        pts = (a[:, None] + s * (b - a)[:, None]).reshape(-1, 3)
        gap = np.min(
            np.linalg.norm(pts[:, None, :] - surf[None], axis=-1) - np.repeat(r, s.shape[1])[:, None]
        )
        uv = project(np.concatenate([pts, fk.tip_pos, corners]), intr)
        m = 20
        inside = (uv[:, 0] > m) & (uv[:, 0] < intr.width - m) & (uv[:, 1] > m) & (uv[:, 1] < intr.height - m)
        if gap >= 0.10 and np.all(inside):
            return q
    raise Rejected("out_of_view", "no start pose with hand and object in view")


def _write_frames(
    tmp: Path,
    take: Take,
    intr,
    rng: np.random.Generator,
    color_format: str,
    jpeg_quality: int,
    sensor_model: dict,
    label: str,
) -> None:
    """Render every frame through the sensor model: color/, depth/, labels/mask/."""
    scene = take.scene
    d = mujoco.MjData(scene.model)
    frames = take.qpos_frames()
    sleeve = scene.sleeve_geoms
    t_start = last = time.perf_counter()
    with CameraRenderer(scene, intr.width, intr.height) as cam:
        for i, qpos in enumerate(frames):
            d.qpos[:] = qpos
            mujoco.mj_forward(scene.model, d)
            f = cam.render(d)
            dark = np.isin(f.geom, sleeve) if len(sleeve) else None
            depth = sensor_mod.depth_image(
                f.depth, rng, dark, depth_scale=intr.depth_scale, **sensor_model["depth"]
            )
            rgb = sensor_mod.color_image(f.rgb, rng, **sensor_model["color"])
            name = f"{i:06d}"
            if color_format == "jpg":
                _write_jpg(tmp / "color" / f"{name}.jpg", rgb, jpeg_quality)
            else:
                write_png(tmp / "color" / f"{name}.png", rgb)
            write_png(tmp / "depth" / f"{name}.png", depth)
            write_png(
                tmp / "labels" / "mask" / f"{name}.png",
                (f.geom == scene.object_visual).astype(np.uint8) * 255,
            )
            now = time.perf_counter()
            if now - last > 5.0 or i == len(frames) - 1:
                rate = (i + 1) / (now - t_start)
                log.info(
                    "%s: rendered %d/%d frames, %.1f frames/s, ETA %.0f s",
                    label,
                    i + 1,
                    len(frames),
                    rate,
                    (len(frames) - i - 1) / rate,
                )
                last = now


def _write_jpg(path: Path, rgb: np.ndarray, quality: int) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    ok, buf = cv2.imencode(
        ".jpg", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, int(quality)]
    )
    if not ok:
        raise RuntimeError(f"could not encode {path}")
    atomic.write_bytes(path, buf.tobytes())


def leftovers(obj_dir: Path, capture: str) -> list[Path]:
    """Temporary folders of ``capture`` that a killed run left in ``obj_dir``: the work folder
    ``.<capture>.<8 random characters>`` (``tempfile.mkdtemp``) and the replaced capture
    ``.<capture>.old.<pid>`` (``_replace_dir``); another capture's never match."""
    pattern = re.compile(rf"\.{re.escape(capture)}\.([a-z0-9_]{{8}}|old\.\d+)")
    if not obj_dir.is_dir():
        return []
    return sorted(p for p in obj_dir.iterdir() if p.is_dir() and pattern.fullmatch(p.name))


def remove_leftovers(obj_dir: Path, capture: str) -> None:
    for stale in leftovers(obj_dir, capture):
        log.info("%s: removing the temporary folder of a killed run", stale)
        shutil.rmtree(stale, ignore_errors=True)


def _replace_dir(tmp: Path, out: Path) -> None:
    """Put the finished folder in place; an older capture of ours (or an empty folder) goes."""
    check_overwrite(out)
    if out.exists():
        trash = out.with_name(f".{out.name}.old.{os.getpid()}")
        os.replace(out, trash)
        os.replace(tmp, out)
        shutil.rmtree(trash, ignore_errors=True)
    else:
        os.replace(tmp, out)
