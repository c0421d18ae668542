"""Synthetic capture generator throughput and rejection rate (issue: foundation).

Keys written to benchmarks/out/synth.json:

    synth_fps          frames per second of the whole generator: simulated (physics, grasp
                       planning and rehearsal, rejected segments included) + rendered through the
                       sensor model + written to disk, = frames / (simulate_s + render_s)
    reject_rate        rejected segment attempts / all segment attempts (a segment is the
                       protocol start or one grasp cycle; a rejected one is regenerated)
    simulate_fps       simulated frames per second (rejections included)
    render_fps         rendered + written frames per second
    frames, attempts, rejected, rejected_<reason>   totals over the takes

Full run: one 20 s take of each demo object (box, bottle, banana), every frame rendered.
--quick (under 60 s): one 10 s box take (one grasp cycle), its first 60 frames rendered.

--objects NAME ...: per object, the whole path a user's object takes (benchmarks/bench_objects.py): a
config synth.objects entry or a built-in test shape (mug, sphere, lying_cylinder, l_block,
open_scan) laid out in a scratch raw folder (--raw, default benchmarks/out/raw/), its true mesh
made as rule demo_mesh makes it (a mesh file repaired, ``repair_s``), one capture ``test_000``
(--seconds, default 20; 640x480 unless the config says otherwise) made as rule synth makes it
(``model_s``: the simulator's CoACD object model), then ``hoic validate`` on the folder
(``validate_ok``). Per object: benchmarks/out/<name>.json (keys above, ``repair_*``,
``validate_*``), and <name>_<key> in benchmarks/out/synth.json; the capture stays for
``benchmarks/tracking.py --raw benchmarks/out/raw``.

    python benchmarks/synth.py --objects mug sphere lying_cylinder l_block open_scan
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
import bench_objects  # noqa: E402  (benchmarks/bench_objects.py)

from hoic import config as config_mod  # noqa: E402
from hoic.synth import generate as gen  # noqa: E402
from hoic.synth.objects import make_mesh  # noqa: E402
from hoic.synth.take import REJECT_REASONS  # noqa: E402

OUT = Path(__file__).parent / "out" / "synth.json"
MASS = {"box": 0.021, "bottle": 0.05, "banana": 0.028}


def run_take(cfg: dict, name: str, seconds: float, render_frames: int | None, seed: int, work: Path) -> dict:
    """Simulate one take of a demo object and render (some of) its frames into ``work``."""
    spec = cfg["objects"][name]
    mesh = make_mesh(spec["shape"], spec["extents_mm"])
    meta = {
        "name": name,
        "mass": MASS[spec["shape"]],
        "color_hints": {"object_rgb": [200, 60, 45], "hand_rgb": [205, 155, 125]},
    }
    c = cfg["camera"]
    intr = gen.camera_intrinsics(c, cfg["fps"])
    gen.build_object_model(mesh, meta, work / f"{name}_object", cfg["coacd_threshold"])
    stats = {"attempts": 0, **{f"rejected_{r}": 0 for r in REJECT_REASONS}}
    take, _, _, render_seq = gen.simulate_take(
        work / f"{name}_object",
        mesh,
        meta,
        spec["shape"],
        intr,
        seconds,
        gen.capture_seed(seed, name, "bench"),
        stats,
        max_attempts=cfg["max_attempts"],
        substeps=cfg["substeps"],
        max_penetration_mm=cfg["max_penetration_mm"],
        view_margin_px=cfg["view_margin_px"],
        gains=cfg["gains"],
        contact=cfg["contact"],
        skin=cfg["skin"],
        motion=cfg["motion"],
        label=name,
    )
    frames = len(take.log.qpos)
    if render_frames is not None:  # render only the first frames (quick mode)
        for k in take.log.__dict__:
            if k.startswith("contact"):
                continue
            del getattr(take.log, k)[render_frames:]
    t0 = time.perf_counter()
    gen._write_frames(
        work / name,
        take,
        intr,
        np.random.default_rng(render_seq),
        cfg["color_format"],
        cfg["jpeg_quality"],
        cfg["sensor"],
        name,
    )
    stats["render_s"] = time.perf_counter() - t0
    stats["rendered"] = len(take.log.qpos)
    stats["frames"] = frames
    return stats


def run_object(name: str, cfg: dict, seconds: float, scratch: Path) -> dict:
    """One object through rules demo_mesh and synth into ``scratch``/<name>/, then ``hoic validate``."""
    import contextlib
    import io

    from hoic import cli
    from hoic.synth.objects import REPAIR_REPORT, write_true_mesh

    obj, entry = bench_objects.prepare(name, cfg, scratch)
    t0 = time.perf_counter()
    write_true_mesh(obj / "mesh.obj", entry)
    repair_s = time.perf_counter() - t0
    synth = dict(cfg["synth"], objects={**cfg["synth"]["objects"], name: entry})
    t0 = time.perf_counter()
    stats = gen.generate_capture(obj, bench_objects.CAPTURE, seconds, cfg["seed"], **synth)
    wall = time.perf_counter() - t0
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = cli.main(["validate", str(obj)])
    problems = [line for line in buf.getvalue().splitlines() if line.strip() and not line.endswith(": ok")]
    for line in problems:
        print(f"  validate: {line}")
    n_rej = sum(stats[f"rejected_{r}"] for r in REJECT_REASONS)
    sim_fps = stats["frames"] / stats["simulate_s"]
    ren_fps = stats["frames"] / stats["render_s"]
    out = {
        "synth_fps": 1.0 / (1.0 / sim_fps + 1.0 / ren_fps),
        "reject_rate": n_rej / max(1, stats["attempts"]),
        "simulate_fps": sim_fps,
        "render_fps": ren_fps,
        "frames": stats["frames"],
        "attempts": stats["attempts"],
        "rejected": n_rej,
        **{f"rejected_{r}": stats[f"rejected_{r}"] for r in REJECT_REASONS},
        "repair_s": repair_s,
        "model_s": wall - stats["simulate_s"] - stats["render_s"],
        "simulate_s": stats["simulate_s"],
        "render_s": stats["render_s"],
        "synth_wall_s": wall,
        "validate_ok": int(rc == 0),
        "validate_problems": len(problems),
    }
    rep = obj / REPAIR_REPORT
    if rep.is_file():
        r = json.loads(rep.read_text())
        out.update(
            repair_input_faces=r["input_faces"],
            repair_output_faces=r["output_faces"],
            repair_voxel_fill=int(r["method"].startswith("voxel fill")),
            **{f"repair_dev_{k}_mm": r["deviation_mm"][k] for k in ("mean", "p95", "max")},
        )
        out["_method"] = r["method"]
    return out


def main_objects(args, cfg: dict) -> int:
    import logging

    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(message)s")
    scratch = Path(args.raw)
    rows = {}
    for name in args.objects:
        print(f"{name}: demo_mesh + synth ({args.seconds:g} s) into {scratch / name}", flush=True)
        rows[name] = run_object(name, cfg, args.seconds, scratch)
        bench_objects.write_results(
            name,
            {
                f"synth_{k}" if not k.startswith(("synth_", "reject", "repair_", "validate_")) else k: v
                for k, v in rows[name].items()
                if not k.startswith("_")
            },
        )
    print(
        f"{'object':15s} {'repair':24s} {'repair_s':>8s} {'model_s':>7s} {'sim_s':>6s} {'render_s':>8s} "
        f"{'attempts':>8s} {'rejected':>8s} {'reject_rate':>11s} {'validate':>8s}"
    )
    for name, r in rows.items():
        method = r.pop("_method", "procedural")
        print(
            f"{name:15s} {method:24s} {r['repair_s']:8.1f} {r['model_s']:7.1f} {r['simulate_s']:6.1f} "
            f"{r['render_s']:8.1f} {r['attempts']:8d} {r['rejected']:8d} {r['reject_rate']:11.3f} "
            f"{'ok' if r['validate_ok'] else 'FAILED':>8s}"
        )
    flat = {f"{n}_{k}": v for n, r in rows.items() for k, v in r.items()}
    flat["reject_rate"] = float(np.mean([r["reject_rate"] for r in rows.values()]))
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(flat, indent=1))
    missed = [n for n, r in rows.items() if r["reject_rate"] > 0.5 or not r["validate_ok"]]
    print(
        "wrote benchmarks/out/<object>.json; reject_rate <= 0.5 and validate ok missed by: "
        f"{', '.join(missed) or 'none'}"
    )
    return 0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="one short box take, 60 frames rendered (< 60 s)")
    ap.add_argument("--config", default=str(Path(__file__).resolve().parent.parent / "config.yaml"))
    ap.add_argument("--objects", nargs="+", help="per object: demo_mesh + synth + hoic validate (see above)")
    ap.add_argument("--seconds", type=float, default=20.0, help="capture length with --objects")
    ap.add_argument("--raw", default=str(bench_objects.SCRATCH), help="scratch raw folder with --objects")
    args = ap.parse_args()
    cfg = config_mod.load(args.config)
    if args.objects:
        sys.exit(main_objects(args, cfg))
    synth = cfg["synth"]
    plan = [("box", 10.0, 60)] if args.quick else [(n, 20.0, None) for n in ("box", "bottle", "banana")]
    rows = []
    with tempfile.TemporaryDirectory(prefix="hoic_bench_synth_") as work:
        for name, seconds, render in plan:
            rows.append((name, run_take(synth, name, seconds, render, cfg["seed"], Path(work))))
    tot = {
        k: sum(r[k] for _, r in rows) for k in ("frames", "rendered", "attempts", "simulate_s", "render_s")
    }
    rej = {r: sum(s[f"rejected_{r}"] for _, s in rows) for r in REJECT_REASONS}
    sim_fps = tot["frames"] / tot["simulate_s"]
    ren_fps = tot["rendered"] / tot["render_s"]
    out = {
        "synth_fps": 1.0 / (1.0 / sim_fps + 1.0 / ren_fps),
        "reject_rate": sum(rej.values()) / max(1, tot["attempts"]),
        "simulate_fps": sim_fps,
        "render_fps": ren_fps,
        "frames": tot["frames"],
        "attempts": tot["attempts"],
        "rejected": sum(rej.values()),
        **{f"rejected_{r}": v for r, v in rej.items()},
        "quick": int(args.quick),
    }
    print(
        f"{'object':8s} {'frames':>7s} {'rendered':>8s} {'sim fps':>8s} {'render fps':>10s} {'attempts':>8s} "
        f"{'rejected':>8s}"
    )
    for name, s in rows:
        n_rej = sum(s[f"rejected_{r}"] for r in REJECT_REASONS)
        print(
            f"{name:8s} {s['frames']:7d} {s['rendered']:8d} {s['frames'] / s['simulate_s']:8.1f} "
            f"{s['rendered'] / s['render_s']:10.1f} {s['attempts']:8d} {n_rej:8d}"
        )
    print(
        f"synth_fps {out['synth_fps']:.2f}  reject_rate {out['reject_rate']:.3f}  "
        f"(simulate {sim_fps:.1f} fps, render {ren_fps:.1f} fps)"
    )
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(out, indent=1))
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
