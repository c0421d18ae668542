"""Kinematic estimator vs ground truth, per object on its test capture (issue 3 targets).

For each object: track the test capture (one process, one OpenMP thread: ``track_fps`` is the
processing rate of segmentation + hand fit + object ICP/TSDF at 320x240, image decoding excluded),
build the object model from the test capture's fusion plus every other capture's
work/<obj>/<cap>/fusion.npz that the pipeline already made (``reconstruct_s``: canonical fusion, mesh
clean-up, CoACD, MJCF), write kinematic.npz, and only then, for evaluation, register the
reconstructed mesh to the true one (raw/<obj>/mesh.obj) to compare object poses and the mesh.
Metrics come from ``hoic.eval.evaluate.evaluate_trajectory`` (the same code as the final table).

    python benchmarks/tracking.py            # every demo object with a test capture, whole captures
    python benchmarks/tracking.py --quick    # box only, first 120 frames, under a minute
    python benchmarks/tracking.py --raw benchmarks/out/raw --objects mug sphere   # the captures of
        # benchmarks/synth.py --objects (their test capture only: no other captures' fusion)

Writes benchmarks/out/tracking.json: <obj>_<key> per object and <key> averaged over objects; and
per object benchmarks/out/<obj>.json (merged with benchmarks/synth.py's keys there), with the true
shape's rotation symmetries found (``symmetries``, ``symmetry_tol_mm``).
Targets: ape_px_median <= 12, obj_iou_median >= 0.80, obj_pos_err_mm_median <= 10,
obj_rot_err_deg_median <= 10, chamfer_mm <= 3, lost_frame_pct <= 2, track_fps >= 30, reconstruct_s <= 120.
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")  # one core, as the target says

import argparse  # noqa: E402
import json  # noqa: E402
import logging  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import bench_objects  # noqa: E402  (benchmarks/bench_objects.py)

from hoic import config as config_mod  # noqa: E402
from hoic.capture import Capture, load_object_yaml  # noqa: E402
from hoic.eval.evaluate import evaluate_trajectory, load_trajectory  # noqa: E402
from hoic.eval.tracking import write_alignment  # noqa: E402
from hoic.object.canonical import build_object, write_kinematic  # noqa: E402
from hoic.tracking.track import track_capture  # noqa: E402

TARGETS = {
    "ape_px_median": ("<=", 12.0),
    "obj_iou_median": (">=", 0.80),
    "obj_pos_err_mm_median": ("<=", 10.0),
    "obj_rot_err_deg_median": ("<=", 10.0),
    "chamfer_mm": ("<=", 3.0),
    "lost_frame_pct": ("<=", 2.0),
    "track_fps": (">=", 30.0),
    "reconstruct_s": ("<=", 120.0),
}
KEYS = (
    "ape_px_median",
    "fingertip_err_mm_median",
    "obj_pos_err_mm_median",
    "obj_rot_err_deg_median",
    "obj_iou_median",
    "chamfer_mm",
    "lost_frame_pct",
    "pen_mm",
    "hand_acc_cm_s2",
    "obj_acc_cm_s2",
    "track_fps",
    "reconstruct_s",
)


def _median(x) -> float:
    x = np.asarray(x, float)
    return float(np.median(x[np.isfinite(x)])) if np.isfinite(x).any() else float("nan")


def bench_object(obj: str, cfg: dict, work: Path | None, tmp: Path, max_frames: int, raw_root: Path) -> dict:
    raw = raw_root / obj
    meta = load_object_yaml(raw)
    cap_name = meta["test_captures"][0]
    cap_dir = raw / cap_name
    out = tmp / obj
    tcfg = dict(cfg["tracking"], max_frames=max_frames)
    s = track_capture(
        cap_dir, meta, out / cap_name / "track.npz", out / cap_name / "fusion.npz", seed=cfg["seed"], **tcfg
    )
    fusion = {cap_name: out / cap_name / "fusion.npz"}
    for f in sorted((work / obj).glob("*/fusion.npz")) if work is not None else ():
        if f.parent.name != cap_name:
            fusion[f.parent.name] = f
    t0 = time.perf_counter()
    model = build_object(fusion, meta, out / "object", seed=cfg["seed"], **cfg["object_model"])
    reconstruct_s = time.perf_counter() - t0
    write_kinematic(out / cap_name / "track.npz", out / "object", cap_name, out / cap_name / "kinematic.npz",
                    capture_dir=cap_dir, refit=cfg["kinematic"], seed=cfg["seed"])
    # evaluation only from here: the true mesh aligns the canonical frame for the 3-D errors
    align = write_alignment(out / "object", raw / meta.get("mesh", "mesh.obj"), out / "object" / "align.json")
    capture = Capture.open(cap_dir)
    T = s["frames"]
    traj = load_trajectory(out / cap_name / "kinematic.npz")
    kin = dict(np.load(out / cap_name / "kinematic.npz"))
    full = _Truncated(capture, T)
    ev = evaluate_trajectory(
        traj,
        full,
        out / "object",
        method="kinematic",
        world_from_camera=kin["world_from_camera"],
        object_from_true=np.asarray(align["object_from_true_symmetric"]),
        any_rotation=bool(align["any_rotation"]),
        **cfg["metrics"],
    )
    se, row = ev.series, ev.row
    return {
        "ape_px_median": _median(se["ape_px"]),
        "fingertip_err_mm_median": _median(se["fingertip_err_mm"]),
        "obj_pos_err_mm_median": _median(se["obj_pos_err_mm"]),
        "obj_rot_err_deg_median": _median(se["obj_rot_err_deg"]),
        "obj_iou_median": _median(se["obj_iou"]),
        "chamfer_mm": float(align["chamfer_mm"]),
        "lost_frame_pct": float(s["lost_pct"]),
        "hand_lost_pct": float(s["hand_lost_pct"]),
        "object_lost_pct": float(s["object_lost_pct"]),
        "pen_mm": float(row["pen_mm"]),
        "hand_acc_cm_s2": float(row["hand_smo"]),
        "obj_acc_cm_s2": float(row["obj_smo"]),
        "track_fps": float(s["track_fps"]),
        "reconstruct_s": reconstruct_s,
        "frames": T,
        "captures_fused": len(fusion),
        "parts": model["parts"],
        "symmetries": int(align["symmetries"]),
        "any_rotation": int(align["any_rotation"]),
        "symmetry_tol_mm": float(align["symmetry_tol_mm"]),
        "align_fitness": float(align["fitness"]),
    }


class _Truncated:
    """A capture seen through its first n frames (labels cut to match), for --quick runs."""

    def __init__(self, cap: Capture, n: int):
        self._cap, self._n = cap, n
        self.path, self.intrinsics, self.name = cap.path, cap.intrinsics, cap.name

    def __len__(self) -> int:
        return self._n

    def labels(self):
        lab = self._cap.labels()
        if lab is None:
            return None
        return {
            k: (v[: self._n] if k in ("fingertips_px", "hand_pose", "object_pose", "fingertips_3d") else v)
            for k, v in lab.items()
        }

    def object_mask(self, i: int):
        return self._cap.object_mask(i)

    def __getattr__(self, name):
        return getattr(self._cap, name)


def _missed(r: dict) -> list[str]:
    return [k for k, (op, v) in TARGETS.items() if not (r[k] <= v if op == "<=" else r[k] >= v)]


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="box only, first 120 frames")
    p.add_argument("--objects", nargs="*", default=None)
    p.add_argument("--raw", default=str(ROOT / "raw"), help="raw folder of the objects")
    p.add_argument(
        "--work",
        default=None,
        help="pipeline outputs (other captures' fusion.npz); default work/ with the project's raw/, "
        "none with another --raw",
    )
    p.add_argument("--max-frames", type=int, default=None)
    p.add_argument("--keep", default=None, help="keep each object's track, object model and alignment here")
    p.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE",
                   help="config overrides, dotted keys, YAML values (e.g. tracking.carry.enabled=false)")  # fmt: skip
    args = p.parse_args()
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(message)s")
    cfg = bench_objects.apply_overrides(config_mod.load(ROOT / "config.yaml"), args.set)
    raw_root = Path(args.raw).resolve()
    work = Path(args.work) if args.work else (ROOT / "work" if raw_root == (ROOT / "raw").resolve() else None)
    objects = args.objects or (["box"] if args.quick else sorted(cfg["synth"]["objects"]))
    max_frames = args.max_frames if args.max_frames is not None else (120 if args.quick else 0)
    results = {}
    with tempfile.TemporaryDirectory(prefix="bench_tracking_") as tmp:
        tmp = args.keep or tmp
        for obj in objects:
            if not (raw_root / obj / "object.yaml").is_file():
                print(f"{obj}: no {raw_root / obj / 'object.yaml'}, skipped")
                continue
            try:
                results[obj] = r = bench_object(obj, cfg, work, Path(tmp), max_frames, raw_root)
                bench_objects.write_results(
                    obj, {f"tracking_{k}" if k in ("frames", "parts") else k: v for k, v in r.items()}
                )
                print(f"{obj}: " + ", ".join(f"{k} {r[k]:.2f}" for k in KEYS), flush=True)
            except (OSError, ValueError) as e:
                print(f"{obj}: skipped ({e})")
    if not results:
        print("no object could be benchmarked (run `snakemake -c2 raw/box/test_000/intrinsics.json` first)")
        return 1
    flat = {}
    print(f"{'metric':26s}" + "".join(f"{o:>10s}" for o in results) + "    target")
    for k in KEYS:
        vals = [results[o][k] for o in results]
        tgt = TARGETS.get(k)
        t = f"{tgt[0]} {tgt[1]:g}" if tgt else ""
        print(f"{k:26s}" + "".join(f"{v:10.2f}" for v in vals) + f"    {t}")
        for o in results:
            flat[f"{o}_{k}"] = results[o][k]
        flat[k] = float(np.nanmean(vals))
    for o in results:
        for k in (
            "frames",
            "captures_fused",
            "parts",
            "symmetries",
            "any_rotation",
            "symmetry_tol_mm",
            "align_fitness",
        ):
            flat[f"{o}_{k}"] = results[o][k]
    flat["quick"] = int(args.quick)
    flat["overrides"] = list(args.set)
    out = ROOT / "benchmarks" / "out" / "tracking.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp_out = out.with_suffix(".json.tmp")
    tmp_out.write_text(json.dumps(flat, indent=1))
    os.replace(tmp_out, out)
    for o, r in results.items():
        print(
            f"{o}: {'every rotation' if r['any_rotation'] else r['symmetries']} rotation symmetries at "
            f"{r['symmetry_tol_mm']:.2f} mm; targets missed: "
            f"{', '.join(_missed(r)) or 'none'}"
        )
    missed = _missed(flat)
    print(
        f"wrote {out} and benchmarks/out/<object>.json; targets missed (mean over objects): "
        f"{', '.join(missed) if missed else 'none'}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
