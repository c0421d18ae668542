"""Object model for the simulator: visual mesh -> CoACD convex parts -> MJCF free body (Sec. 4.1).

Files written per object (``write_object_model``)::

    <out>/mesh.obj              visual mesh, metres, canonical object frame
    <out>/collision/part_NNN.obj  convex collision parts, offset inwards by ``shrink_mm``
    <out>/object.xml            MJCF: one free body ``object`` with explicit mass and inertia

Mass comes from ``mass`` (kg) or ``density`` (kg/m^3). Inertia is computed from a closed volume:
the visual mesh when it is watertight, else the union of the convex parts (scans and TSDF meshes
need not be closed, and a shell inertia of an open scan would be wrong).

A mesh file (``model_from_mesh_file``: ``hoic object-model``, the ground-truth object model) is
checked first (``check_mesh``: a triangle mesh with finite vertices enclosing a volume), and an open
one is closed before CoACD (``closed_solid``), which takes a minute on an open mesh and crashes on
an empty one.
"""

from __future__ import annotations

import logging
import os
import shutil
import tempfile
import time
import warnings
from dataclasses import dataclass
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np
import trimesh
from scipy.spatial import ConvexHull, HalfspaceIntersection, QhullError

from hoic.capture import CaptureError

log = logging.getLogger(__name__)

OBJECT_BODY = "object"
OBJECT_JOINT = "object_root"


@dataclass(frozen=True)
class MassProperties:
    """Mass (kg), centre of mass (3,) in the object frame, inertia (3, 3) about the centre of mass."""

    mass: float
    com: np.ndarray
    inertia: np.ndarray
    volume: float


def mass_properties(
    mesh: trimesh.Trimesh,
    parts: list[trimesh.Trimesh],
    mass: float | None = None,
    density: float | None = None,
) -> MassProperties:
    """Mass properties of the object volume; exactly one of ``mass`` / ``density`` is given."""
    if (mass is None) == (density is None):
        raise ValueError("give exactly one of mass or density")
    solids = [mesh] if mesh.is_watertight and mesh.volume > 0 else parts
    vol = float(sum(s.volume for s in solids))
    if vol <= 0:
        raise ValueError("object volume is not positive: the mesh is empty or inside out")
    rho = density if density is not None else mass / vol
    m = rho * vol
    com = sum(s.volume * s.center_mass for s in solids) / vol
    inertia = np.zeros((3, 3))
    for s in solids:
        # trimesh gives the inertia about the part's own centre of mass for unit density
        c = s.center_mass - com
        ms = rho * s.volume
        inertia += rho * s.moment_inertia + ms * (np.dot(c, c) * np.eye(3) - np.outer(c, c))
    return MassProperties(float(m), np.asarray(com), inertia, vol)


def shrink_convex(part: trimesh.Trimesh, offset: float) -> trimesh.Trimesh:
    """Move every face plane of a convex part inwards by ``offset`` metres (exact inward offset).

    Scaling about the centroid, as the paper did by hand, does not keep a non-convex object's
    parts inside the visual surface; an inward offset of each convex part does.
    """
    hull = ConvexHull(part.vertices)
    eq = hull.equations.copy()  # n . x + d <= 0, unit outward n
    eq[:, 3] += offset
    interior = part.vertices.mean(axis=0)
    if np.max(eq[:, :3] @ interior + eq[:, 3]) >= 0:
        # part thinner than 2 * offset: keep a scaled-down copy instead of deleting material
        scaled = part.copy()
        scaled.apply_translation(-interior)
        scaled.apply_scale(0.5)
        scaled.apply_translation(interior)
        return scaled
    pts = HalfspaceIntersection(eq, interior).intersections
    return trimesh.convex.convex_hull(pts)


def cap_vertices(part: trimesh.Trimesh, max_vertices: int) -> trimesh.Trimesh:
    """Convex hull of at most ``max_vertices`` of the part's own vertices (farthest-point order,
    starting from the vertex farthest from the centroid). A hull of a subset of a convex part's
    vertices lies inside the part, so the cap never pushes the collision model outwards; the inward
    offset of ``shrink_convex`` adds vertices where faces meet, hence the cap after it."""
    v = np.asarray(part.vertices, float)
    if len(v) <= max_vertices:
        return part
    c = v.mean(axis=0)
    pick = [int(np.argmax(np.linalg.norm(v - c, axis=1)))]
    dist = np.linalg.norm(v - v[pick[0]], axis=1)
    while len(pick) < max_vertices:
        k = int(np.argmax(dist))
        pick.append(k)
        dist = np.minimum(dist, np.linalg.norm(v - v[k], axis=1))
    return trimesh.convex.convex_hull(v[pick])


def _run_coacd(v: np.ndarray, f: np.ndarray, **kw) -> list:
    import coacd

    coacd.set_log_level("error")
    out = coacd.run_coacd(coacd.Mesh(v, f), decimate=True, **kw)
    return [(np.asarray(a), np.asarray(b)) for a, b in out]


def _coacd_worker(folder: str) -> None:
    """Entry point of the CoACD child process: folder/in.npz (v, f, kw as JSON) -> folder/out.npz."""
    import json

    with np.load(Path(folder) / "in.npz") as z:
        v, f, kw = z["v"], z["f"], json.loads(str(z["kw"]))
    out = _run_coacd(v, f, **kw)
    arrays = {f"v{i}": a for i, (a, _) in enumerate(out)} | {f"f{i}": b for i, (_, b) in enumerate(out)}
    np.savez(Path(folder) / "out.npz", n=len(out), **arrays)


# Fallbacks of a CoACD run that exceeds its time limit: coarser threshold, then a shallower search.
_COACD_FALLBACKS = (
    {},
    {
        "threshold_factor": 2.0,
        "mcts_iterations": 30,
        "mcts_nodes": 10,
        "mcts_max_depth": 2,
        "resolution": 500,
    },
    {"threshold_factor": 4.0, "mcts_iterations": 10, "mcts_nodes": 5, "mcts_max_depth": 1, "resolution": 300},
)


COACD_SCRATCH_PREFIX = "hoic_coacd_"


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process: alive
        return True
    return True


def remove_stale_scratch(root: str | os.PathLike | None = None) -> list[Path]:
    """Remove the CoACD scratch folders (``hoic_coacd_<pid>_*`` in the system temp folder) whose
    process is gone: a killed object stage cannot remove its own. Returns the removed paths."""
    root = Path(root or tempfile.gettempdir())
    removed = []
    for d in root.glob(f"{COACD_SCRATCH_PREFIX}*_*"):
        pid = d.name[len(COACD_SCRATCH_PREFIX) :].split("_", 1)[0]
        if d.is_dir() and pid.isdigit() and not _pid_alive(int(pid)):
            shutil.rmtree(d, ignore_errors=True)
            removed.append(d)
    return removed


def _run_coacd_limited(v: np.ndarray, f: np.ndarray, time_limit_s: float, **kw) -> list:
    """CoACD in a child process that is killed after ``time_limit_s``, then retried with a coarser
    threshold and a shallower tree search (``_COACD_FALLBACKS``; the last one has no limit). CoACD's
    run time is unbounded on a badly covered, concave reconstruction (minutes where a clean one takes
    seconds), and its search cannot be interrupted from Python."""
    import json
    import subprocess
    import sys

    remove_stale_scratch()
    # scratch named by this process, so that the next run removes it should this one be killed
    with tempfile.TemporaryDirectory(prefix=f"{COACD_SCRATCH_PREFIX}{os.getpid()}_") as tmp:
        for attempt, fb in enumerate(_COACD_FALLBACKS):
            k = dict(kw)
            k.update({n: x for n, x in fb.items() if n != "threshold_factor"})
            k["threshold"] = kw["threshold"] * fb.get("threshold_factor", 1.0)
            np.savez(Path(tmp) / "in.npz", v=v, f=f, kw=json.dumps(k))
            code = f"from hoic.object.model import _coacd_worker; _coacd_worker({tmp!r})"
            last = attempt == len(_COACD_FALLBACKS) - 1
            try:
                r = subprocess.run(
                    [sys.executable, "-c", code],
                    timeout=None if last else time_limit_s,
                    capture_output=True,
                    text=True,
                )
            except subprocess.TimeoutExpired:
                log.warning(
                    "CoACD: not done in %.0f s with %s (attempt %d); trying a coarser decomposition",
                    time_limit_s,
                    {n: x for n, x in k.items() if n != "seed"},
                    attempt + 1,
                )
                continue
            if r.returncode != 0:
                raise RuntimeError(f"CoACD worker failed: {r.stderr.strip().splitlines()[-1:]}")
            with np.load(Path(tmp) / "out.npz") as z:
                return [(z[f"v{i}"], z[f"f{i}"]) for i in range(int(z["n"]))]
    raise AssertionError("unreachable: the last CoACD fallback has no time limit")


class _InsideTest:
    """Signed distance to a closed mesh (open3d ray casting, negative inside)."""

    def __init__(self, mesh: trimesh.Trimesh):
        import open3d as o3d

        self._o3d = o3d
        self.scene = o3d.t.geometry.RaycastingScene()
        tm = o3d.geometry.TriangleMesh(
            o3d.utility.Vector3dVector(np.asarray(mesh.vertices, float)),
            o3d.utility.Vector3iVector(np.asarray(mesh.faces, np.int32)),
        )
        self.scene.add_triangles(o3d.t.geometry.TriangleMesh.from_legacy(tm))

    def protrusion(self, part: trimesh.Trimesh, samples: int = 400, quantile: float = 1.0) -> float:
        """How far (m) the part's vertices and surface points stand out of the mesh (0 if inside):
        the ``quantile`` of their signed distances (1 = the farthest)."""
        pts = np.concatenate([part.vertices, part.sample(samples, seed=0)]).astype(np.float32)
        sd = self.scene.compute_signed_distance(self._o3d.core.Tensor(pts)).numpy()
        return float(max(np.quantile(sd, quantile), 0.0))


def convex_parts(
    mesh: trimesh.Trimesh,
    threshold: float = 0.02,
    max_convex_hull: int = 16,
    max_ch_vertex: int = 48,
    shrink_mm: float = 1.5,
    seed: int = 0,
    time_limit_s: float = 0.0,
    convex_volume_ratio: float = 0.0,
    protrusion_quantile: float = 1.0,
    coacd_faces: int = 0,
    coacd_options: dict | None = None,
) -> list[trimesh.Trimesh]:
    """CoACD decomposition, capped in hull count and vertices per hull for MuJoCo speed,
    each hull offset inwards by ``shrink_mm`` so the collision model sits inside the mesh, then
    capped again to ``max_ch_vertex`` vertices (``cap_vertices``: the offset adds vertices).
    For a closed mesh, a part that still stands out of the surface (CoACD's concavity tolerance)
    is offset further by the amount it stands out. ``time_limit_s`` > 0 bounds each CoACD run (see
    ``_run_coacd_limited``).

    ``convex_volume_ratio`` > 0: a closed mesh filling at least that fraction of its convex hull
    is its own hull (one part, no CoACD): a reconstructed box or can is convex up to noise, and
    CoACD splits such a surface into thin slabs that shrink far inside it. ``protrusion_quantile``
    < 1 lets the farthest few surface points of a part (a hull's sharp corner over a reconstructed
    rounded edge) stand out instead of pulling the whole part that far in. ``coacd_faces`` > 0: a
    mesh with more faces is decomposed on a copy decimated to that many (CoACD's time grows with the
    faces), and the parts are still offset to stay inside ``mesh`` itself. ``coacd_options``: more
    keyword arguments of ``coacd.run_coacd`` (its tree search: ``mcts_iterations``, ...)."""
    t0 = time.time()
    src = mesh
    if coacd_faces > 0 and len(mesh.faces) > coacd_faces:
        from hoic.tracking.reconstruction import decimate

        src = decimate(mesh, coacd_faces)
        log.info("CoACD on a copy decimated from %d to %d faces", len(mesh.faces), len(src.faces))
    v, f = np.asarray(src.vertices, float), np.asarray(src.faces, np.int32)
    kw = dict(threshold=threshold, max_convex_hull=max_convex_hull, max_ch_vertex=max_ch_vertex, seed=seed)
    kw.update(coacd_options or {})
    fill = (
        mesh.volume / mesh.convex_hull.volume if mesh.is_watertight and mesh.convex_hull.volume > 0 else 0.0
    )
    if convex_volume_ratio > 0 and fill >= convex_volume_ratio:
        hull = mesh.convex_hull
        raw = [(np.asarray(hull.vertices), np.asarray(hull.faces))]
        log.info(
            "convex: the mesh fills %.1f %% of its hull (>= %.1f %%): one part, no CoACD",
            100 * fill,
            100 * convex_volume_ratio,
        )
    elif time_limit_s <= 0:
        raw = _run_coacd(v, f, **kw)
    else:
        raw = _run_coacd_limited(v, f, time_limit_s, **kw)
    log.info(
        "CoACD: %d parts in %.1f s (the mesh fills %.1f %% of its hull)",
        len(raw),
        time.time() - t0,
        100 * fill,
    )
    inside = _InsideTest(mesh) if mesh.is_watertight else None
    parts = []
    for v, f in raw:
        hull = trimesh.Trimesh(np.asarray(v), np.asarray(f), process=True).convex_hull
        if hull.volume <= 1e-12:
            continue
        offset = shrink_mm * 1e-3
        part = cap_vertices(shrink_convex(hull, offset), max_ch_vertex)
        # CoACD's hulls may stand out of a concave surface by up to its concavity threshold; where a
        # shrunk part still does, offset that part further by what stands out (a few rounds)
        for _ in range(3):
            out = inside.protrusion(part, quantile=protrusion_quantile) if inside is not None else 0.0
            if out <= 1e-4:
                break
            offset += out + 1e-4
            part = cap_vertices(shrink_convex(hull, offset), max_ch_vertex)
        parts.append(part)
    if not parts:
        raise ValueError("CoACD returned no convex part with volume")
    return parts


# A mesh file of an object: metres, hand-held (a larger one is likely in millimetres), and a solid.
MESH_UNITS = {"mm": 1e-3, "cm": 1e-2, "m": 1.0}  # synth.objects.<name>.mesh_units
MAX_EXTENT_M = 2.0
MIN_VOLUME_M3 = 1e-9  # 1 mm^3: a flat or collapsed mesh encloses (next to) none


def _enclosed_volume(mesh: trimesh.Trimesh) -> float:
    """Volume of a watertight mesh (either orientation), else of its convex hull (0 if flat)."""
    if mesh.is_watertight:
        return abs(float(mesh.volume))
    try:
        return float(ConvexHull(mesh.vertices).volume)
    except (QhullError, ValueError):  # coplanar or too few points
        return 0.0


def check_mesh(path: str | os.PathLike, units: str | None = None) -> tuple[trimesh.Trimesh | None, list[str]]:
    """Load a mesh file and check that it can be an object model: a format trimesh reads, triangles,
    finite vertices, a size in metres, a volume. ``units`` (a key of ``MESH_UNITS``): the file's
    length unit, the mesh scaled to metres before the size and volume checks (None: metres, as an
    object.yaml mesh). Returns (mesh, problems naming the file)."""
    path = Path(path)
    if not path.is_file():
        return None, [f"{path}: missing"]
    fmt = path.suffix.lower().lstrip(".")
    if fmt not in trimesh.available_formats():
        return None, [f"{path}: not a mesh format trimesh reads ({path.suffix!r}; e.g. .obj, .stl, .ply)"]
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # numpy warnings of trimesh on degenerate input
            mesh = trimesh.load(path, force="mesh", process=False)  # processing drops NaN vertices
    except Exception as e:  # noqa: BLE001 - trimesh's parsers raise many kinds on a bad file
        return None, [f"{path}: not a readable {fmt} mesh ({type(e).__name__}: {e})"]
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        return None, [f"{path}: no triangles in it (not a triangle mesh in {fmt} format)"]
    if not np.isfinite(mesh.vertices).all():
        return None, [f"{path}: vertex coordinates are not all finite (NaN or inf)"]
    mesh.process()  # as trimesh.load does by default: merge duplicate vertices, drop unused ones
    if units is not None:
        mesh.apply_scale(MESH_UNITS[units])
    size = float(np.max(mesh.extents))
    if size > MAX_EXTENT_M:
        unit_text = (
            "meshes are in metres; is it in millimetres?"
            if units is None
            else (f"read in mesh_units {units}; are the units right?")
        )
        return None, [f"{path}: {size:g} m across (more than {MAX_EXTENT_M:g} m): {unit_text}"]
    vol = _enclosed_volume(mesh)
    if vol < MIN_VOLUME_M3:
        return None, [
            f"{path}: encloses no volume ({vol * 1e9:.3g} mm^3, extents "
            f"{' x '.join(f'{e * 1e3:.3g}' for e in mesh.extents)} mm): a flat or degenerate mesh "
            "is no solid object"
        ]
    return mesh, []


def load_mesh(path: str | os.PathLike) -> trimesh.Trimesh:
    """``check_mesh`` that raises CaptureError with its problems."""
    mesh, probs = check_mesh(path)
    if probs:
        raise CaptureError(probs)
    return mesh


def closed_solid(mesh: trimesh.Trimesh) -> tuple[trimesh.Trimesh, trimesh.Trimesh, str]:
    """(visual mesh, closed solid for the collision model and the inertia, what was done) of a
    checked mesh. A watertight mesh is its own solid (faces turned outwards if they are not). An
    open one gets its holes filled (trimesh.repair.fill_holes: holes of a few edges); when that does
    not close it, the solid is its convex hull: one part without CoACD, which on an open mesh runs
    for a minute and is no better defined. A concave object's hull is larger than the object."""
    if mesh.is_watertight:
        if mesh.is_volume:
            return mesh, mesh, "watertight"
        mesh = mesh.copy()
        trimesh.repair.fix_normals(mesh)
        return mesh, mesh, "watertight, faces inconsistently oriented or inside out: turned outwards"
    filled = mesh.copy()
    trimesh.repair.fill_holes(filled)
    if filled.is_watertight:
        trimesh.repair.fix_normals(filled)
        if filled.is_volume:
            added = len(filled.faces) - len(mesh.faces)
            return (
                filled,
                filled,
                (
                    f"not watertight: holes filled with {added} triangles "
                    "(trimesh.repair.fill_holes); the filled mesh is the visual mesh, "
                    "collision model (CoACD) and inertia"
                ),
            )
    return (
        mesh,
        mesh.convex_hull,
        (
            "not watertight and its holes too large to fill: collision model and "
            "inertia from its convex hull (one part, no CoACD)"
        ),
    )


def model_from_mesh_file(
    mesh_path: str | os.PathLike,
    out_dir: str | os.PathLike,
    name: str,
    mass: float | None = None,
    density: float | None = None,
    threshold: float = 0.02,
    max_convex_hull: int = 16,
    max_ch_vertex: int = 48,
    shrink_mm: float = 1.5,
    seed: int = 0,
) -> tuple[MassProperties, int]:
    """Object model of a mesh file (checked, closed if open, CoACD, MJCF) written to ``out_dir``;
    returns (mass properties, number of collision parts). CaptureError naming the file if the
    mesh cannot be an object; nothing is written then."""
    mesh = load_mesh(mesh_path)
    visual, solid, how = closed_solid(mesh)
    (log.info if how == "watertight" else log.warning)("%s: %s", mesh_path, how)
    parts = convex_parts(
        solid,
        threshold=threshold,
        max_convex_hull=max_convex_hull,
        max_ch_vertex=max_ch_vertex,
        shrink_mm=shrink_mm,
        seed=seed,
        convex_volume_ratio=0.0 if solid is visual else 0.999,
    )
    props = write_object_model(out_dir, name, visual, parts, mass=mass, density=density, solid=solid)
    return props, len(parts)


def model_for_object(
    mesh_path: str | os.PathLike, out_dir: str | os.PathLike, meta: dict, cfg: dict, seed: int = 0
) -> tuple[MassProperties, int]:
    """``model_from_mesh_file`` with an object.yaml's name and mass or density (``meta``) and the
    config's ``object_model`` section (``cfg``): the CLI's and the ground-truth stage's call."""
    return model_from_mesh_file(
        mesh_path,
        out_dir,
        meta["name"],
        mass=meta.get("mass"),
        density=meta.get("density"),
        threshold=cfg["coacd_threshold"],
        max_convex_hull=cfg["max_convex_hull"],
        max_ch_vertex=cfg["max_ch_vertex"],
        shrink_mm=cfg["shrink_mm"],
        seed=seed,
    )


def _atomic_dir(out: Path):
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    return Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))


def write_object_model(
    out_dir: str | os.PathLike,
    name: str,
    mesh: trimesh.Trimesh,
    parts: list[trimesh.Trimesh],
    mass: float | None = None,
    density: float | None = None,
    friction: float = 1.0,
    rgba: tuple[float, float, float, float] = (0.8, 0.3, 0.2, 1.0),
    extra_files: dict[str, str] | None = None,
    solid: trimesh.Trimesh | None = None,
) -> MassProperties:
    """Write mesh.obj, collision/part_*.obj and object.xml into ``out_dir`` atomically
    (a temporary folder renamed into place, so a killed run leaves no half-written model).
    ``extra_files`` (name -> text) are written into the same folder, inside the same rename.
    ``solid``: the closed volume of the inertia when it is not ``mesh`` (``closed_solid``)."""
    out = Path(out_dir)
    props = mass_properties(mesh if solid is None else solid, parts, mass=mass, density=density)
    tmp = _atomic_dir(out)
    try:
        (tmp / "collision").mkdir()
        mesh.export(tmp / "mesh.obj")
        for i, p in enumerate(parts):
            p.export(tmp / "collision" / f"part_{i:03d}.obj")
        (tmp / "object.xml").write_text(object_mjcf(name, props, len(parts), friction, rgba))
        for fname, text in (extra_files or {}).items():
            (tmp / fname).write_text(text)
        if out.exists():
            shutil.rmtree(out)
        tmp.rename(out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return props


def object_mjcf(
    name: str, props: MassProperties, n_parts: int, friction: float, rgba: tuple[float, ...]
) -> str:
    """MJCF text of the object (data written to a file, read back by MuJoCo's parser).

    Collision parts: group 3, contype = conaffinity = 1 (see the bit table in hand.xml).
    Visual mesh: group 1, no collision.
    """
    evals, evecs = np.linalg.eigh(props.inertia)
    if np.linalg.det(evecs) < 0:
        evecs[:, 0] *= -1
    from hoic.geometry import mat_to_quat

    iquat = mat_to_quat(evecs)
    f = lambda a: " ".join(f"{x:.9g}" for x in np.ravel(a))  # noqa: E731
    assets = ['    <mesh name="visual" file="mesh.obj" inertia="shell"/>']
    geoms = [
        f'      <geom name="visual" type="mesh" mesh="visual" group="1" contype="0" conaffinity="0" '
        f'mass="0" rgba="{f(rgba)}"/>'
    ]
    for i in range(n_parts):
        assets.append(f'    <mesh name="part_{i:03d}" file="collision/part_{i:03d}.obj"/>')
        geoms.append(
            f'      <geom name="collision_{i:03d}" type="mesh" mesh="part_{i:03d}" group="3" contype="1" '
            f'conaffinity="1" condim="3" friction="{friction:g} 0.005 0.0001" mass="0" '
            'rgba="0.3 0.6 0.9 0.4"/>'
        )
    return "\n".join(
        [
            f"<mujoco model={quoteattr(name)}>",
            '  <compiler angle="radian" inertiafromgeom="false"/>',
            "  <asset>",
            *assets,
            "  </asset>",
            "  <worldbody>",
            f'    <body name="{OBJECT_BODY}">',
            f'      <freejoint name="{OBJECT_JOINT}"/>',
            f'      <inertial pos="{f(props.com)}" quat="{f(iquat)}" mass="{props.mass:.9g}" '
            f'diaginertia="{f(np.maximum(evals, 1e-12))}"/>',
            *geoms,
            "    </body>",
            "  </worldbody>",
            "</mujoco>",
            "",
        ]
    )
