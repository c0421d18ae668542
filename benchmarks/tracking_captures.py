"""The tracker's object motion on every capture, training captures included (they become the
policy's references and the canonical mesh), against the synthetic ground truth.

benchmarks/tracking.py measures each object's test capture after the full alignment of the
reconstructed mesh to the true one; a training capture has no such alignment of its own, so here
each capture's tracked *motion* is compared (``hoic.eval.tracking.relative_motion_error``: no object
model, no alignment, measured at the true mesh's centre from the first tracked frame on).

    python benchmarks/tracking_captures.py                  # every demo capture, re-tracked, 2 jobs
    python benchmarks/tracking_captures.py --from-work      # the pipeline's work/<obj>/<cap>/track.npz
    python benchmarks/tracking_captures.py --set tracking.object.fuse_free_space=1.0   # an override

Prints one row per capture and per object (mean over its captures) and writes
benchmarks/out/tracking_captures.json: <obj>_<cap>_<key> and <obj>_<key>, keys err_mm_median,
err_mm_p95, off_20mm_pct (frames whose motion error exceeds 20 mm, lost frames included: they
hold the last pose), lost_pct.
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")  # one core per tracked capture

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from concurrent.futures import ProcessPoolExecutor, as_completed  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import trimesh  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import bench_objects  # noqa: E402  (benchmarks/bench_objects.py)

from hoic import config as config_mod  # noqa: E402
from hoic.capture import Capture, load_object_yaml  # noqa: E402
from hoic.eval.tracking import relative_motion_error  # noqa: E402
from hoic.geometry import pose_to_mat  # noqa: E402
from hoic.tracking.track import load_track, track_capture  # noqa: E402

KEYS = ("err_mm_median", "err_mm_p95", "off_20mm_pct", "lost_pct")


def _track(cap_dir: str, out: str, cfg: dict) -> str:
    cap = Path(cap_dir)
    track_capture(cap, load_object_yaml(cap.parent), Path(out) / "track.npz", Path(out) / "fusion.npz",
                  seed=cfg["seed"], **dict(cfg["tracking"], log_every=10**9))  # fmt: skip
    return str(Path(out) / "track.npz")


def capture_row(track_npz: Path, cap_dir: Path) -> dict:
    """The motion errors of one tracked capture against its labels."""
    tr = load_track(track_npz)
    labels = Capture.open(cap_dir).labels()
    if labels is None or "object_pose" not in labels:
        raise ValueError(f"{cap_dir / 'labels' / 'labels.npz'}: no ground-truth object_pose")
    mesh_file = cap_dir.parent / load_object_yaml(cap_dir.parent).get("mesh", "mesh.obj")
    centre = trimesh.load(mesh_file, force="mesh").bounds.mean(axis=0)
    lost = np.asarray(tr["object_lost"], bool)
    W_track, W_true = pose_to_mat(tr["object_pose_local"]), pose_to_mat(labels["object_pose"])
    err = 1e3 * relative_motion_error(W_track, W_true, centre, ~lost)
    e = err[np.isfinite(err)]
    return {
        "err_mm_median": float(np.median(e)),
        "err_mm_p95": float(np.percentile(e, 95)),
        "off_20mm_pct": float(100 * np.mean(e > 20)),
        "lost_pct": float(100 * lost.mean()),
    }


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--objects", nargs="*", default=None)
    p.add_argument("--raw", default=str(ROOT / "raw"))
    p.add_argument("--from-work", action="store_true", help="read work/<obj>/<cap>/track.npz, track nothing")
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE",
                   help="config overrides, dotted keys, YAML values")  # fmt: skip
    args = p.parse_args()
    cfg = bench_objects.apply_overrides(config_mod.load(ROOT / "config.yaml"), args.set)
    raw = Path(args.raw)
    objects = args.objects or sorted(cfg["synth"]["objects"])
    caps = [(o, c.parent.name) for o in objects for c in sorted((raw / o).glob("*/intrinsics.json"))]
    if not caps:
        print(f"no captures under {raw} (run `snakemake -c2 raw/box/test_000/intrinsics.json` first)")
        return 1
    tracks: dict[tuple[str, str], Path] = {}
    with tempfile.TemporaryDirectory(prefix="bench_tracking_captures_") as tmp:
        if args.from_work:
            tracks = {k: ROOT / "work" / k[0] / k[1] / "track.npz" for k in caps}
        else:
            t0 = time.perf_counter()
            with ProcessPoolExecutor(args.jobs) as ex:
                futs = {ex.submit(_track, str(raw / o / c), f"{tmp}/{o}/{c}", cfg): (o, c) for o, c in caps}
                for n, f in enumerate(as_completed(futs), 1):
                    tracks[futs[f]] = Path(f.result())
                    el = time.perf_counter() - t0
                    print(f"tracked {'/'.join(futs[f])} ({n}/{len(caps)}, {n / el * 60:.1f} captures/min, "
                          f"ETA {el / n * (len(caps) - n):.0f} s)", flush=True)  # fmt: skip
        rows = {k: capture_row(tracks[k], raw / k[0] / k[1]) for k in caps}
    flat: dict = {"overrides": list(args.set), "from_work": int(args.from_work)}
    print(f"{'capture':22s}" + "".join(f"{k:>15s}" for k in KEYS))
    for (o, c), r in rows.items():
        print(f"{o + '/' + c:22s}" + "".join(f"{r[k]:15.1f}" for k in KEYS))
        flat.update({f"{o}_{c}_{k}": r[k] for k in KEYS})
    for o in objects:
        rs = [r for (oo, _), r in rows.items() if oo == o]
        if rs:
            m = {k: float(np.mean([r[k] for r in rs])) for k in KEYS}
            print(f"{o + ' (mean of ' + str(len(rs)) + ')':22s}" + "".join(f"{m[k]:15.1f}" for k in KEYS))
            flat.update({f"{o}_{k}": m[k] for k in KEYS})
    out = ROOT / "benchmarks" / "out" / "tracking_captures.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.with_suffix(".tmp").write_text(json.dumps(flat, indent=1))
    os.replace(out.with_suffix(".tmp"), out)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
