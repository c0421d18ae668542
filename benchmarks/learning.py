"""Learning report (issue: physics core): train the demo profile on the box ground-truth references
and measure what the policy does. Not a unit test: the full run takes about 15 minutes on 2 cores
(run it niced, alone).

Keys written to benchmarks/out/learning.json:

    samples                  environment steps used for training
    dataset_frames           reference frames trained on
    train_seconds            wall time of the training run
    avg_reward_last          mean per-step reward r = r_mimic * r_phys over the last 10 iterations
    avg_reward_first         the same over the first 10 iterations
    residual_force_n_first   mean ||f_res|| (N) of the contact model over the first 10 iterations
    residual_force_n_last    ... over the last 10 iterations (should be lower)
    compensation_force_n_first / _last   mean ||f_c|| the policy applies
    eval_reward              mean reward of the exported (deterministic) policy, no early stop
    obj_pos_err_mm           mean object position error vs the reference, deterministic policy
    obj_rot_err_deg          mean object rotation error
    fingertip_err_mm         mean fingertip position error
    eval_residual_force_n    mean ||f_res|| of the deterministic policy
    eval_frames              frames evaluated
    zero_policy_*            the same four errors for the zero action (PD on the reference, no
                             compensation): what learning must beat

``--quick`` trains a few iterations (< 60 s) to check the script, not the learning.
References: the ground truth of the box's synthetic train captures (raw/box/<cap>/labels/,
``snakemake -c2 work/box/validated.txt`` makes them) with the true object model, packaged here
into benchmarks/out/learning/ by the real package code (``hoic.dataset.package``,
``hoic.object_model``); ``--dataset`` takes any dataset.npz instead; with neither, the scripted
demo clip (hoic.sim.demo) stands in and the script says so.
"""

from __future__ import annotations

import argparse
import copy
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from hoic import config as config_mod  # noqa: E402
from hoic import dataset  # noqa: E402
from hoic.sim.demo import demo_reference  # noqa: E402
from hoic.train import load_policy, make_env, read_curves, train  # noqa: E402

OUT = Path(__file__).parent / "out" / "learning.json"


def evaluate(policy, ref, cfg, num_envs: int = 16, steps: int = 150, seed: int = 1) -> dict:
    """Roll the deterministic policy (or the zero action when ``policy`` is None) from random
    reference frames without early termination; errors against the reference."""
    env = make_env(ref, num_envs, seed, cfg["env"], cfg["rewards"], cfg["contact_model"], terminate=False)
    # the end of the curriculum: the reward a converged policy is judged by
    env.rewards.iteration = int(cfg["rewards"]["curriculum"].get("iterations", 0))
    acc = {k: [] for k in ("reward", "obj_pos", "obj_rot", "tip", "res")}
    for _ in range(steps):
        obs = env.observe()
        if policy is None:
            act = np.zeros((num_envs, env.num_actions))
        else:
            with torch.no_grad():
                act = policy(torch.from_numpy(obs)).numpy().astype(float)
        res = env.step(act)
        ok = ~res.diverged
        t = env.frame_idx
        acc["reward"].append(res.reward[ok])
        acc["obj_pos"].append(res.terms["object_position_error"][ok])
        acc["obj_rot"].append(res.terms["object_rotation_error"][ok])
        tip_err = np.linalg.norm(env.frame.tip_pos - env.ref_tip_pos[t], axis=2).mean(axis=1)
        acc["tip"].append(tip_err[ok])
        acc["res"].append(res.terms["residual_force"][ok])
        env.reset(np.flatnonzero(res.truncated | res.terminated))
    env.close()
    m = {k: float(np.mean(np.concatenate(v))) for k, v in acc.items()}
    return {
        "reward": m["reward"],
        "obj_pos_err_mm": 1e3 * m["obj_pos"],
        "obj_rot_err_deg": np.degrees(m["obj_rot"]),
        "fingertip_err_mm": 1e3 * m["tip"],
        "residual_force_n": m["res"],
        "frames": steps * num_envs,
    }


def box_ground_truth(out: Path, cfg: dict) -> Path | None:
    """dataset.npz of the box's train captures' ground truth (None when there are no captures)."""
    import trimesh

    from hoic import object_model
    from hoic.capture import list_captures, load_object_yaml

    raw = Path("raw/box")
    if not raw.is_dir():
        return None
    meta = load_object_yaml(raw)
    caps = [c for c in list_captures(raw) if (raw / c / "labels" / "labels.npz").is_file()]
    train_caps = [c for c in caps if c not in meta["test_captures"]]
    if not train_caps:
        return None
    xml = out / "object" / "object.xml"
    if not xml.is_file():
        om = cfg["object_model"]
        mesh = trimesh.load(raw / meta.get("mesh", "mesh.obj"), force="mesh")
        parts = object_model.convex_parts(
            mesh,
            threshold=om["coacd_threshold"],
            max_convex_hull=om["max_convex_hull"],
            max_ch_vertex=om["max_ch_vertex"],
            shrink_mm=cfg["package"]["ground_truth_shrink_mm"],
        )
        object_model.write_object_model(
            xml.parent, "box", mesh, parts, mass=meta.get("mass"), density=meta.get("density")
        )
    ds = out / "dataset.npz"
    dataset.package(
        {c: raw / c / "labels" / "labels.npz" for c in train_caps},
        {},
        xml,
        ds,
        source="ground_truth",
        table_height=cfg["package"]["table_height"],
        min_clip_frames=cfg["package"]["min_clip_frames"],
    )
    return ds


def window(curves: dict, tag: str, first: bool, n: int = 10) -> float:
    series = curves.get(tag, [])
    if not series:
        return float("nan")
    vals = [v for _, v in (series[:n] if first else series[-n:])]
    return float(np.mean(vals))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="a few iterations (< 60 s): checks the script")
    ap.add_argument("--dataset", default=None, help="a dataset.npz (default: the box ground truth)")
    ap.add_argument("--out", default=None, help="policy folder (default: a fresh temporary folder)")
    ap.add_argument("--profile", default="demo")
    args = ap.parse_args()
    cfg = config_mod.load(Path(__file__).resolve().parent.parent / "config.yaml")
    tmp = tempfile.TemporaryDirectory()
    ds = Path(args.dataset) if args.dataset else box_ground_truth(OUT.parent / "learning", cfg)
    if ds is None or not ds.is_file():
        print(
            "no box captures with labels (snakemake -c2 work/box/validated.txt makes them): using the "
            "scripted demo clip instead; these numbers are NOT the learning report"
        )
        ds = Path(tmp.name) / "dataset.npz"
        dataset.save(demo_reference(Path(tmp.name) / "object", frames=90, clips=4), ds)
    cfg = copy.deepcopy(cfg)
    if args.quick:
        cfg["train"]["profiles"]["quick"] = {"num_envs": 16, "num_steps_per_env": 16, "samples": 16 * 16 * 6}
        args.profile = "quick"
    out = Path(args.out) if args.out else Path(tmp.name) / "policy"
    t0 = time.time()
    summary = train(ds, out, config=cfg, profile=args.profile)
    seconds = time.time() - t0
    curves = read_curves(out)
    ref = dataset.load(ds)
    steps = 20 if args.quick else 150
    trained = evaluate(load_policy(out / "exported" / "policy.pt"), ref, cfg, steps=steps)
    zero = evaluate(None, ref, cfg, steps=steps)
    res = {
        "samples": float(summary["samples"]),
        "dataset_frames": float(ref.num_frames),
        "train_seconds": seconds,
        "avg_reward_first": window(curves, "reward/reward", True),
        "avg_reward_last": window(curves, "reward/reward", False),
        "residual_force_n_first": window(curves, "env/residual_force", True),
        "residual_force_n_last": window(curves, "env/residual_force", False),
        "compensation_force_n_first": window(curves, "env/compensation_force", True),
        "compensation_force_n_last": window(curves, "env/compensation_force", False),
        "episode_length_last": window(curves, "Train/mean_episode_length", False),
        "eval_reward": trained["reward"],
        "obj_pos_err_mm": trained["obj_pos_err_mm"],
        "obj_rot_err_deg": trained["obj_rot_err_deg"],
        "fingertip_err_mm": trained["fingertip_err_mm"],
        "eval_residual_force_n": trained["residual_force_n"],
        "eval_frames": float(trained["frames"]),
        "zero_policy_reward": zero["reward"],
        "zero_policy_obj_pos_err_mm": zero["obj_pos_err_mm"],
        "zero_policy_obj_rot_err_deg": zero["obj_rot_err_deg"],
        "zero_policy_fingertip_err_mm": zero["fingertip_err_mm"],
        "zero_policy_residual_force_n": zero["residual_force_n"],
    }
    print(f"dataset {ds} ({ref.num_frames} frames, {len(ref.clip_start)} clips), profile {args.profile}")
    print(f"{'key':32s} {'value':>12s}")
    for k, v in res.items():
        print(f"{k:32s} {v:12.4g}")
    falls = res["residual_force_n_last"] < res["residual_force_n_first"]
    print(f"residual force falls over training: {'yes' if falls else 'NO'}")
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(res, indent=1))
    tmp.cleanup()


if __name__ == "__main__":
    main()
