"""``hoic`` command line: one sub-command per pipeline stage, for one-off use outside Snakemake.

Each sub-command is a small function ``cmd_<name>(args)`` registered in ``build_parser``; it loads
config.yaml (``--config``), calls one library function and reports problems without a traceback.
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

from hoic import config as config_mod
from hoic import paths
from hoic.capture import CaptureError


def _config(args) -> dict:
    return config_mod.load(args.config)


def cmd_validate(args) -> int:
    """Check raw/<object>/ (object.yaml and every capture); print every problem with its file."""
    from hoic.capture import validate_object

    total = 0
    for obj in args.objects:
        probs = validate_object(obj, check_pixels=not args.quick)
        for p in probs:
            print(p)
        total += len(probs)
        if not probs:
            print(f"{obj}: ok")
    return 1 if total else 0


def cmd_object_model(args) -> int:
    """Build the simulator's object model (visual mesh, CoACD parts, MJCF) from a mesh file."""
    from hoic.capture import load_object_yaml
    from hoic.object import model as object_model

    cfg = _config(args)["object_model"]
    meta = load_object_yaml(args.object_dir)
    # checks the mesh first (CaptureError naming it)
    props, n = object_model.model_for_object(args.mesh, args.out, meta, cfg)
    print(f"{args.out}: {n} convex parts, mass {props.mass * 1e3:.1f} g")
    return 0


def cmd_track(args) -> int:
    """Kinematic tracking of captures: raw/<obj>/<cap> -> <out>/<cap>/{track,fusion}.npz."""
    import os

    os.environ.setdefault("OMP_NUM_THREADS", "1")
    from hoic.capture import load_object_yaml
    from hoic.tracking.track import track_capture

    cfg = _config(args)
    tcfg = dict(cfg["tracking"])
    if args.max_frames is not None:
        tcfg["max_frames"] = args.max_frames
    for c in args.captures:
        c = Path(c)
        out = Path(args.out) / c.name
        s = track_capture(
            c, load_object_yaml(c.parent), out / "track.npz", out / "fusion.npz", seed=cfg["seed"], **tcfg
        )
        print(f"{out}: {s['frames']} frames, lost {s['lost_pct']:.1f} %, {s['track_fps']:.1f} frames/s")
    return 0


def cmd_object(args) -> int:
    """Object model from tracked captures (<work>/<cap>/fusion.npz) -> <work>/object/, then every
    capture's kinematic.npz in the canonical object frame."""
    import os

    os.environ.setdefault("OMP_NUM_THREADS", "1")
    from hoic.capture import load_object_yaml
    from hoic.object.canonical import build_object, write_kinematic

    cfg = _config(args)
    work = Path(args.work)
    fusion = {f.parent.name: f for f in sorted(work.glob("*/fusion.npz"))}
    if not fusion:
        raise FileNotFoundError(f"{work}: no */fusion.npz (run hoic track first)")
    meta = load_object_yaml(args.object_dir)
    s = build_object(fusion, meta, work / "object", seed=cfg["seed"], **cfg["object_model"])
    print(f"{work / 'object'}: {s['parts']} parts, {s['faces']} faces, {s['reconstruct_s']:.1f} s")
    for c in fusion:
        write_kinematic(work / c / "track.npz", work / "object", c, work / c / "kinematic.npz",
                        capture_dir=Path(args.object_dir) / c, refit=cfg["kinematic"], seed=cfg["seed"])
        print(f"{work / c / 'kinematic.npz'}")
    return 0


def cmd_evaluate(args) -> int:
    """The paper's metrics for trajectories of one capture (``method=path.npz`` each); prints the
    rows, optionally writes metrics.csv/md/png and the capture's rerun recording."""
    import contextlib
    import tempfile

    from hoic import record
    from hoic.eval import evaluate, metrics_table

    cfg = _config(args)
    trajs = dict(t.split("=", 1) if "=" in t else (Path(t).stem, t) for t in args.trajectories)
    kinematic = args.kinematic or trajs.get("kinematic")
    if kinematic is None:
        print("error: give --kinematic (the tracker's kinematic.npz) or kinematic=<file>", file=sys.stderr)
        return 2
    if args.record and not args.out:
        print("error: --record writes <out>/<capture>.rrd: give --out", file=sys.stderr)
        return 2
    obj = Path(args.object_dir).resolve().parent.name
    # without --out the evaluation files are scratch (only the printed table is kept)
    with contextlib.nullcontext(args.out) if args.out else tempfile.TemporaryDirectory() as folder:
        out = Path(folder)
        rows, evals = [], {}
        for method, path in trajs.items():
            evals[method] = out / f"eval_{method}.npz"
            ev = evaluate.evaluate_file(
                path,
                kinematic,
                args.capture,
                args.object_dir,
                evals[method],
                method=method,
                alignment=args.alignment,
                **cfg["metrics"],
            )
            rows.append(ev.row)
        print(metrics_table.markdown_text(obj, rows))
        if args.out:
            metrics_table.write_metrics(obj, rows, *(out / f"metrics.{e}" for e in ("csv", "md", "png")))
        if args.record:
            rrd = out / f"{Path(args.capture).name}.rrd"
            refined = trajs.get("hoic")
            record.record_file(rrd, args.capture, kinematic, refined, args.object_dir, evals, **cfg["record"])
            print(f"recording: {rrd} (open with: rerun {rrd})")
    return 0


def cmd_package(args) -> int:
    """Package references into a dataset.npz (hoic.learn.dataset.package) from explicit files."""
    from hoic.learn import dataset

    cfg = _config(args)["package"]
    if args.source:
        cfg["source"] = args.source

    def pick(items):  # CAPTURE=file, or the capture folder the file is in
        out = {}
        for i in items:
            name, path = i.split("=", 1) if "=" in i else (None, i)
            p = Path(path)
            out[name or (p.parent.parent.name if p.parent.name == "labels" else p.parent.name)] = path
        return out

    keys = ("source", "table_height", "min_clip_frames")  # ground_truth_shrink_mm: rule ground_truth_object
    ref = dataset.package(
        pick(args.train), pick(args.test or []), args.object_xml, args.out, **{k: cfg[k] for k in keys}
    )
    print(f"{args.out}: {len(ref.clip_start)} clips, {ref.num_frames} frames at {ref.fps:g} Hz")
    return 0


def cmd_train(args) -> int:
    """Train (or resume) a policy on a dataset.npz with the config's train profile."""
    from hoic.learn.train import train

    summary = train(args.dataset, args.out, config=_config(args), profile=args.profile, seed=args.seed)
    print(
        f"{args.out}: {summary['iterations']} iterations, {summary['samples']:.3g} samples, "
        f"{summary['samples_per_s']:.0f} samples/s; policy {Path(args.out) / 'exported' / 'policy.pt'}"
    )
    return 0


def cmd_synth(args) -> int:
    """Generate one synthetic capture raw/<object>/<capture>/ (simulated, rendered, labelled)."""
    from hoic.synth.generate import generate_capture

    cfg = _config(args)
    seed = cfg["seed"] if args.seed is None else args.seed
    obj_dir = Path(args.raw) / args.object
    stats = generate_capture(obj_dir, args.capture, args.seconds, seed, **cfg["synth"])
    rej = sum(v for k, v in stats.items() if k.startswith("rejected_"))
    print(
        f"{obj_dir / args.capture}: {stats['frames']} frames, {stats['attempts']} attempt(s) "
        f"({rej} rejected), simulated in {stats['simulate_s']:.1f} s, rendered in {stats['render_s']:.1f} s"
    )
    return 0


def cmd_refine(args) -> int:
    """Offline refinement of one kinematic sequence with a trained policy -> refined.npz."""
    from hoic.refine.offline import refine_file

    cfg = _config(args)
    s = refine_file(
        args.kinematic,
        Path(args.policy),
        Path(args.object) / "object.xml",
        args.out,
        table_height=cfg["package"]["table_height"],
        **cfg["refine"],
    )
    print(
        f"{args.out}: {s['frames']} frames, {s['resets']} resets {s['reset_frames'][:10]}, "
        f"{s['refine_fps']:.0f} frames/s"
    )
    return 0


def cmd_live(args) -> int:
    """Play a raw capture at its frame rate through tracker + policy; print FPS and delay."""
    from hoic.capture import write_json
    from hoic.refine.live import run_live

    cap = Path(args.capture)
    work = Path(args.work) if args.work else paths.object_work(cap)
    policy = Path(args.policy) if args.policy else paths.policy_file(work)
    cfg = _config(args)
    live = cfg["refine"]["live"]
    stats = run_live(
        cap,
        work / "object",
        policy,
        config=cfg,
        realtime=live["realtime"] and not args.fast,
        max_frames=args.max_frames if args.max_frames is not None else live["max_frames"],
    )
    print(stats.line())
    if args.out:
        write_json(Path(args.out), stats.__dict__)
    return 0


def cmd_import(args) -> int:
    """Import a camera recording (RealSense .bag, Azure Kinect .mkv, RGB-D folder with timestamps) as
    the raw capture raw/<object>/<capture>, validated; frames it cannot use are named."""
    from hoic.sensors import format_summary, import_options, import_recording

    summary = import_recording(args.recording, args.capture, **import_options(args))
    print(format_summary(Path(args.capture), summary))
    return 0


def cmd_import_all(args) -> int:
    """Import every recording in raw/<object>/recordings/ that has no capture folder yet."""
    from hoic import sensors

    obj = Path(args.object_dir)
    found = sensors.find_recordings(obj)
    if not found:
        raise FileNotFoundError(f"{obj / 'recordings'}: no recordings (.bag, .mkv or folders)")
    failed = 0
    for rec in found:
        out = obj / sensors.capture_name(rec)
        if out.exists():
            print(f"{out}: exists, {rec} not imported again")
            continue
        try:
            summary = sensors.import_recording(rec, out, **sensors.import_options(args))
            print(sensors.format_summary(out, summary))
        except CaptureError as e:
            print(f"error: {e}", file=sys.stderr)
            failed += 1
    return 1 if failed else 0


def cmd_preview(args) -> int:
    """PNG screenshots of the rerun viewer showing a recording at chosen frames. Runs the viewer of
    rerun-sdk headless; it needs a Vulkan driver (no GPU: Mesa's software one, Debian/Ubuntu
    ``apt-get install mesa-vulkan-drivers libvulkan1``). Not part of CI."""
    from hoic.record import preview

    rrd = Path(args.recording)
    if not rrd.is_file():
        print(f"error: {rrd}: no such recording", file=sys.stderr)
        return 2
    out = Path(args.out) if args.out else rrd.with_name(f"{rrd.stem}_preview")
    try:
        paths = preview(rrd, out, args.frames, views=args.views)
    except (RuntimeError, OSError) as e:  # the viewer did not start (no graphics adapter) or answer
        print(
            f"error: the rerun viewer could not run headless here: {e}\n"
            "it needs a Vulkan driver: apt-get install mesa-vulkan-drivers libvulkan1",
            file=sys.stderr,
        )
        return 2
    for p in paths:
        print(p)
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="hoic", description=__doc__.splitlines()[0])
    p.add_argument("--config", default="config.yaml", help="pipeline configuration (default: config.yaml)")
    p.add_argument("-v", "--verbose", action="store_true")
    sub = p.add_subparsers(dest="command", required=True)

    s = sub.add_parser("validate", help="check raw captures and object.yaml")
    s.add_argument("objects", nargs="+", help="raw/<object> folders")
    s.add_argument("--quick", action="store_true", help="skip decoding every image")
    s.set_defaults(func=cmd_validate)

    s = sub.add_parser("object-model", help="mesh + object.yaml -> CoACD parts + object MJCF")
    s.add_argument("object_dir", help="raw/<object> (for object.yaml)")
    s.add_argument("mesh", help="triangle mesh in metres")
    s.add_argument("out", help="output folder")
    s.set_defaults(func=cmd_object_model)

    s = sub.add_parser("evaluate", help="paper metrics (APE, IoU, Phys., Pen., smoothness) of trajectories")
    s.add_argument("capture", help="raw/<object>/<capture>")
    s.add_argument("object_dir", help="work/<object>/object (object.xml, mesh.obj)")
    s.add_argument("trajectories", nargs="+", help="METHOD=file.npz (hand_pose, object_pose)")
    s.add_argument("--kinematic", help="the tracker's kinematic.npz (world frame); default: kinematic=<file>")
    s.add_argument("--alignment", help="JSON with object_from_true (4x4) for the object 3-D errors")
    s.add_argument("--out", help="folder for eval_<method>.npz, metrics.csv/md/png")
    s.add_argument("--record", action="store_true", help="also write <out>/<capture>.rrd (needs --out)")
    s.set_defaults(func=cmd_evaluate)

    s = sub.add_parser("package", help="reference files -> dataset.npz (clips, velocities)")
    s.add_argument("object_xml", help="object MJCF the policy trains with")
    s.add_argument("out", help="dataset.npz to write")
    s.add_argument("--train", nargs="+", required=True, help="CAPTURE=file, or labels/kinematic.npz files")
    s.add_argument("--test", nargs="*", help="held-out CAPTURE=file, listed only")
    s.add_argument("--source", choices=["ground_truth", "kinematic"], help="override package.source")
    s.set_defaults(func=cmd_package)

    s = sub.add_parser("train", help="PPO (rsl-rl) on a dataset.npz; resumes from the newest checkpoint")
    s.add_argument("dataset", help="work/<object>/dataset.npz")
    s.add_argument("out", help="policy folder (checkpoints, exported/policy.pt, curve.png)")
    s.add_argument("--profile", help="train profile (default: train.profile of the config)")
    s.add_argument("--seed", type=int, help="override the config seed")
    s.set_defaults(func=cmd_train)

    s = sub.add_parser("track", help="kinematic hand + object tracking of raw captures")
    s.add_argument("captures", nargs="+", help="raw/<object>/<capture> folders (one object)")
    s.add_argument("out", help="output folder (work/<object>): <out>/<capture>/{track,fusion}.npz")
    s.add_argument("--max-frames", type=int, default=None, help="track only the first n frames")
    s.set_defaults(func=cmd_track)

    s = sub.add_parser("object", help="tracked captures -> canonical mesh, CoACD parts, MJCF, kinematic.npz")
    s.add_argument("object_dir", help="raw/<object> (for object.yaml)")
    s.add_argument("work", help="work/<object> holding <capture>/fusion.npz and track.npz")
    s.set_defaults(func=cmd_object)

    s = sub.add_parser("synth", help="simulate + render one synthetic capture of a demo object (with labels)")
    s.add_argument("object", help="demo object name (config synth.objects)")
    s.add_argument("capture", help="capture name (config synth.captures gives its duration)")
    s.add_argument("--seconds", type=float, help="duration (default: from synth.captures)")
    s.add_argument("--seed", type=int, help="seed (default: the config's seed)")
    s.add_argument("--raw", default="raw", help="raw data folder (default: raw)")
    s.set_defaults(func=cmd_synth)

    s = sub.add_parser("refine", help="trained policy over a kinematic sequence -> refined.npz")
    s.add_argument("kinematic", help="work/<object>/<capture>/kinematic.npz")
    s.add_argument("out", help="refined.npz to write")
    s.add_argument("--policy", required=True, help="work/<object>/policy/exported/policy.pt")
    s.add_argument("--object", required=True, help="object model folder (work/<object>/object)")
    s.set_defaults(func=cmd_refine)

    s = sub.add_parser("live", help="real-time: a raw capture through tracker + policy, FPS and delay")
    s.add_argument("capture", help="raw/<object>/<capture>")
    s.add_argument("--work", help="work/<object> (object/ and policy/; default from the capture's object)")
    s.add_argument("--policy", help="exported policy (default <work>/policy/exported/policy.pt)")
    s.add_argument("--fast", action="store_true", help="as fast as possible, not at the frame rate")
    s.add_argument("--max-frames", type=int, default=None, help="play only the first n frames")
    s.add_argument("--out", help="write the statistics as JSON")
    s.set_defaults(func=cmd_live)

    from hoic.sensors import add_import_options

    s = sub.add_parser("import", help="a RealSense .bag, Azure Kinect .mkv or RGB-D folder -> raw capture")
    s.add_argument("recording", help="the .bag, .mkv or folder (TUM rgb.txt/depth.txt, or color/ + depth/)")
    s.add_argument("capture", help="raw/<object>/<capture> to write (must not exist)")
    add_import_options(s)
    s.set_defaults(func=cmd_import)
    s = sub.add_parser("import-all", help="import raw/<object>/recordings/* not imported yet")
    s.add_argument("object_dir", help="raw/<object>")
    add_import_options(s)
    s.set_defaults(func=cmd_import_all)

    s = sub.add_parser("preview", help="PNG screenshots of the rerun viewer at frames of a .rrd (headless)")
    s.add_argument("recording", help="results/<object>/<capture>.rrd")
    s.add_argument("--frames", type=int, nargs="+", default=[0], help="frames to show (timeline frame)")
    s.add_argument("--out", help="folder for the PNGs (default: <recording>_preview beside it)")
    s.add_argument("--views", action="store_true", help="also one PNG per view on screen")
    s.set_defaults(func=cmd_preview)

    # Further stages register here (synth, track, package, train, refine, evaluate, live).
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(
        level=logging.DEBUG if args.verbose else logging.INFO, format="%(levelname)s %(message)s"
    )
    try:
        return int(args.func(args) or 0)
    except (CaptureError, config_mod.ConfigError, FileNotFoundError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
