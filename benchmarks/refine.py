"""Refinement speed (issue: refinement, evaluation and recordings), measured in one run.

Keys written to benchmarks/out/refine.json:

    inference_ms_per_frame   policy forward pass, batch 1, one torch thread (target <= 1 ms)
    offline_refine_fps       hoic.refine.offline.refine_sequence over a kinematic sequence, one core:
                             frames / wall time, scene and policy loading included (target >= 200)
    offline_step_ms          the same per frame without the set-up (loop only)
    offline_cpu_fps          frames per CPU second of the same run (single-threaded, so this is
                             what an idle core would give; the shared machine's wall time is not)
    load_average             1-minute load average at the start (2 cores: above 2 = contended)
    streaming_refine_fps     hoic.refine.offline.StreamingRefiner on the same frames (sliding window)
    live_fps                 hoic live on a raw capture as fast as it goes: refined frames / wall
                             time, tracker and refiner in two threads (target >= 30 at 320x240
                             processing resolution on 2 cores)
    live_track_ms            tracker thread per frame (segmentation + object + hand)
    live_decode_ms           the player's decoder thread per frame (PNG -> arrays; a camera would
                             hand over raw buffers, so it runs ahead, beside the pipeline)
    live_refine_ms           refiner thread per frame
    live_delay_ms            hoic live at the capture's frame rate: mean delay from a frame's
                             capture time to its refined frame (target <= N frames + 35 ms)
    live_delay_p95_ms, live_delay_target_ms (= N / fps * 1000 + 35), future_frames
    live_processing_ms       fast run: from taking up frame t + N to emitting refined frame t
    live_delay_if_keeping_up_ms  N / fps + live_processing_ms: the delay where the tracker keeps up
                             with the frame rate (where it does not, frames queue and
                             live_delay_ms grows with the capture's length)
    live_realtime_fps        refined frames / wall time in the real-time run
    cores                    CPUs this process may use (os.sched_getaffinity)

Inputs: the pipeline's own files when they exist (work/box/policy/exported/policy.pt,
work/box/test_000/kinematic.npz, raw/box/test_000, work/box/object), else stand-ins made here: a
policy of the configured network trained for one PPO iteration on the scripted demo clip
(hoic.testing.demo; the network size, not its skill, sets the inference cost), the demo clip as the
kinematic sequence, and for the live keys a short synthetic capture (hoic.synth) tracked with the
object frame of its first frames (no canonical model). --quick: shorter sequences.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
import hoic.tracking  # noqa: E402, F401  (one OpenMP thread for open3d, before torch loads OpenMP)
from hoic import config as config_mod  # noqa: E402
from hoic.learn import dataset  # noqa: E402
from hoic.refine import offline as refine
from hoic.testing.demo import demo_motion, demo_reference  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
OUT = Path(__file__).parent / "out" / "refine.json"
SECTIONS = ("env", "rewards", "contact_model")


def standin_policy(tmp: Path, cfg: dict) -> tuple[Path, Path]:
    """(policy.pt, object.xml): the configured network after one PPO iteration on the demo clip."""
    from hoic.learn.train import train

    ref = demo_reference(tmp / "object", frames=30, clips=1)
    dataset.save(ref, tmp / "dataset.npz")
    c = {"seed": 0, **{k: cfg[k] for k in (*SECTIONS, "train")}}
    c["train"] = {
        **c["train"],
        "profile": "bench",
        "profiles": {"bench": {"num_envs": 2, "num_steps_per_env": 8, "samples": 16}},
    }
    c["env"] = {**c["env"], "num_threads": 1}
    train(tmp / "dataset.npz", tmp / "policy", config=c, threads=1)
    return tmp / "policy" / "exported" / "policy.pt", tmp / "object" / "object.xml"


def inference_ms(policy: Path, obs_dim: int, num_actions: int, n: int) -> float:
    p = refine.Policy(policy, obs_dim, num_actions)
    obs = np.random.default_rng(0).normal(size=(n, 1, obs_dim)).astype(np.float32)
    for o in obs[:20]:
        p(o)
    t = time.perf_counter()
    for o in obs:
        p(o)
    return 1e3 * (time.perf_counter() - t) / n


def offline(h, o, fps, xml, policy, kw) -> tuple[float, float, float, float]:
    """(fps with set-up, loop ms per frame, streaming fps, fps per CPU second)."""
    t = time.perf_counter()
    refine.refine_sequence(h[:2], o[:2], fps, xml, policy, **kw)
    setup = time.perf_counter() - t
    t, c = time.perf_counter(), time.process_time()
    refine.refine_sequence(h, o, fps, xml, policy, **kw)
    total, cpu = time.perf_counter() - t, time.process_time() - c
    t = time.perf_counter()
    s = refine.StreamingRefiner(xml, policy, fps, **{k: v for k, v in kw.items() if k != "log_every"})
    for i in range(len(h)):
        s.push(h[i], o[i])
    s.finish()
    stream = time.perf_counter() - t
    return len(h) / total, 1e3 * max(total - setup, 1e-9) / (len(h) - 2), len(h) / stream, len(h) / cpu


def standin_capture(tmp: Path, cfg: dict, seconds: float) -> Path:
    from hoic.synth.generate import generate_capture
    from hoic.synth.objects import make_mesh

    obj = tmp / "raw" / "box"
    obj.mkdir(parents=True)
    (obj / "object.yaml").write_text((ROOT / "raw" / "box" / "object.yaml").read_text())
    make_mesh("box", cfg["synth"]["objects"]["box"]["extents_mm"]).export(obj / "mesh.obj")
    generate_capture(obj, "live_000", seconds, 0, **cfg["synth"])
    return obj / "live_000"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="shorter sequences (under 60 s)")
    ap.add_argument("--object", default="box", help="pipeline object whose files to use when present")
    ap.add_argument(
        "--root", default=str(ROOT), help="folder holding the pipeline's work/ and raw/ (default: here)"
    )
    ap.add_argument("--no-live", action="store_true", help="skip the live keys")
    args = ap.parse_args()
    logging.basicConfig(level=logging.WARNING)
    import torch

    torch.set_num_threads(1)
    cfg = config_mod.load(ROOT / "config.yaml")
    tmp = Path(tempfile.mkdtemp(prefix="hoic_bench_refine_"))
    work = Path(args.root) / "work" / args.object
    policy = work / "policy" / "exported" / "policy.pt"
    xml = work / "object" / "object.xml"
    kin_file = work / "test_000" / "kinematic.npz"
    own = policy.is_file() and xml.is_file() and kin_file.is_file()
    if own:
        kin = refine.read_kinematic(kin_file)
        h, o, fps = kin["hand_pose"], kin["object_pose"], float(kin["fps"])
        cfg = refine_sections(policy, cfg)
    else:
        policy, xml = standin_policy(tmp, cfg)
        h, o = demo_motion(900)
        fps = 30.0
    n = 150 if args.quick else 900
    h, o = h[:n], o[:n]
    kw = dict(
        table_height=cfg["package"]["table_height"],
        **{k: cfg[k] for k in SECTIONS},
        reset_on_deviation=cfg["refine"]["reset_on_deviation"],
        num_threads=1,
    )
    probe = refine.make_env(
        refine.window_reference(h[:2], o[:2], fps, str(xml), kw["table_height"]),
        env=cfg["env"],
        rewards=cfg["rewards"],
        contact_model=cfg["contact_model"],
    )
    obs_dim, num_actions = probe.obs_dim, probe.num_actions
    probe.close()
    res = {
        "cores": float(len(os.sched_getaffinity(0))),
        "future_frames": float(cfg["env"]["future_frames"]),
        "load_average": os.getloadavg()[0],
    }
    res["inference_ms_per_frame"] = inference_ms(policy, obs_dim, num_actions, 300 if args.quick else 2000)
    res["offline_refine_fps"], res["offline_step_ms"], res["streaming_refine_fps"], res["offline_cpu_fps"] = (
        offline(h, o, fps, xml, policy, {**kw, "log_every": 0})
    )
    res["frames"] = float(len(h))
    res["own_pipeline_files"] = float(own)
    if not args.no_live:
        res.update(live(args, cfg, work, policy, xml, tmp, own))
    OUT.parent.mkdir(exist_ok=True)
    OUT.write_text(json.dumps(res, indent=2))
    targets = {
        "inference_ms_per_frame": ("<=", 1.0),
        "offline_refine_fps": (">=", 200.0),
        "live_fps": (">=", 30.0),
        "live_delay_ms": ("<=", res.get("live_delay_target_ms", np.nan)),
    }
    print(f"{'key':28s} {'value':>10s}  target")
    for k, v in res.items():
        t = targets.get(k)
        ok = (
            ""
            if t is None
            else f"{t[0]} {t[1]:.1f} " + ("ok" if (v <= t[1] if t[0] == "<=" else v >= t[1]) else "MISSED")
        )
        print(f"{k:28s} {v:10.2f}  {ok}")
    print(
        f"inputs: {'pipeline files of ' + args.object if own else 'stand-ins (see the docstring)'}; -> {OUT}"
    )


def refine_sections(policy: Path, cfg: dict) -> dict:
    trained = policy.parent.parent / "config.yaml"
    if trained.is_file():
        import yaml

        saved = yaml.safe_load(trained.read_text())
        cfg = {**cfg, **{k: saved[k] for k in SECTIONS if k in saved}}
    return cfg


def live(args, cfg, work, policy, xml, tmp, own) -> dict:
    from hoic.refine.live import run_live

    cap = Path(args.root) / "raw" / args.object / "test_000"
    frames = 60 if args.quick else 300
    if own and cap.is_dir():
        obj_dir = work / "object"
    else:
        cap = standin_capture(tmp, cfg, frames / 30.0)
        obj_dir = xml.parent  # the demo box model, no frames.json: the tracker's own object frame
    fast = run_live(cap, obj_dir, policy, config=cfg, realtime=False, max_frames=frames)
    rt = run_live(cap, obj_dir, policy, config=cfg, realtime=True, max_frames=frames)
    return {
        "live_fps": fast.fps,
        "live_track_ms": fast.track_ms,
        "live_decode_ms": fast.decode_ms,
        "live_refine_ms": fast.refine_ms,
        "live_delay_ms": rt.delay_ms_mean,
        "live_processing_ms": fast.processing_ms,
        "live_delay_if_keeping_up_ms": fast.lookahead_ms + fast.processing_ms,
        "live_delay_p95_ms": rt.delay_ms_p95,
        "live_delay_target_ms": rt.lookahead_ms + 35.0,
        "live_realtime_fps": rt.fps,
        "live_frames": float(frames),
        "live_resets": float(rt.resets),
    }


if __name__ == "__main__":
    main()
