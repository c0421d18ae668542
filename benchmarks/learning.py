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
into benchmarks/out/learning/ by the real package code (``hoic.learn.dataset.package``,
``hoic.object.model``); ``--dataset`` takes any dataset.npz instead; with neither, the scripted
demo clip (hoic.testing.demo) stands in and the script says so.

``--source kinematic`` (``--object``, default box): learning from the pipeline's own references,
judged on the held-out test capture. It trains on ``work/<obj>/dataset.npz`` (rule package: the
train captures' ``package.source`` references, the contact-aware ``heuristic.npz`` by default),
refines each of the dataset's test captures with the exported policy as rule refine does
(``hoic.refine.offline.refine_file`` on ``work/<obj>/<cap>/heuristic.npz``, or ``kinematic.npz`` when
package.source is not heuristic; the ``refine`` section of config.yaml) and evaluates the result
as rule evaluate does (``hoic.eval.evaluate.evaluate_file``, method hoic, config.yaml's ``metrics`` but
``iou_scale`` 0.5, so ``obj_iou`` is close to, not equal to, metrics.csv's). The same is done with
a zero-action policy (PD on the reference plus the base object controller, no residual, no
compensation). Run ``snakemake -c2 work/box/dataset.npz work/box/test_000/heuristic.npz`` first,
then ``python benchmarks/learning.py --source kinematic [--quick]``. Keys written to
benchmarks/out/learning_kinematic.json (means over the test captures):

    samples, dataset_frames, train_seconds, avg_reward_first / _last,
    residual_force_n_first / _last, compensation_force_n_first / _last,
    episode_length_last      as above (the training run)
    eval_captures            test captures refined and evaluated
    eval_frames              their frames (all of them)
    eval_reward              mean per-step reward of the refinement (hoic.refine.offline's summary)
    eval_residual_force_n    mean ||f_res|| of the refinement (N)
    eval_<column>            the evaluation row (hoic.eval.evaluate.COLUMNS): eval_ape_px, eval_obj_iou,
                             eval_phys_pct, eval_pen_mm, eval_hand_smo, eval_obj_smo,
                             eval_fingertip_err_mm, eval_obj_pos_err_mm, eval_obj_rot_err_deg
                             (NaN without ground truth), eval_resets, eval_comp_pct
    zero_policy_<...>        the same eval keys (``eval_`` replaced) for the zero action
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
from hoic.learn import dataset  # noqa: E402
from hoic.learn.train import load_policy, make_env, read_curves, train  # noqa: E402
from hoic.testing.demo import demo_reference  # noqa: E402

OUT = Path(__file__).parent / "out" / "learning.json"
OUT_KINEMATIC = Path(__file__).parent / "out" / "learning_kinematic.json"
IOU_SCALE = 0.5  # render scale of the evaluation's IoU masks (metrics.csv: config.yaml's, 1.0)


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

    from hoic.capture import list_captures, load_object_yaml
    from hoic.object import model as object_model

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


def curve_keys(summary: dict, curves: dict, ref, seconds: float) -> dict:
    """The training run's keys (both modes)."""
    return {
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
    }


class ZeroAction(torch.nn.Module):
    """The zero action as an exported policy: PD on the reference with the base object controller
    only (no residual targets, no compensation)."""

    def __init__(self, num_actions: int):
        super().__init__()
        self.num_actions = num_actions

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return torch.zeros((obs.shape[0], self.num_actions), dtype=obs.dtype)


def zero_policy(folder: Path, cfg: dict) -> Path:
    """A TorchScript zero-action policy of the env's action size as a policy bundle in ``folder``
    (``exported/policy.pt`` + the config.yaml that refinement simulates with); its path."""
    import yaml

    from hoic.learn.train import POLICY_SECTIONS
    from hoic.sim import observation

    n = observation.action_size(bool(cfg["env"]["compensation"]))
    path = folder / "exported" / "policy.pt"
    path.parent.mkdir(parents=True, exist_ok=True)
    torch.jit.script(ZeroAction(n)).save(str(path))
    (folder / "config.yaml").write_text(yaml.safe_dump({k: cfg[k] for k in POLICY_SECTIONS}, sort_keys=False))
    return path


def test_reference(obj: str, cap: str, cfg: dict) -> Path:
    """What rule refine follows on a test capture (the Snakefile's REFINE_REFERENCE)."""
    name = "heuristic" if cfg["package"]["source"] == "heuristic" else "kinematic"
    return Path("work") / obj / cap / f"{name}.npz"


def missing_message(obj: str, cfg: dict, missing: list[Path], test_caps: list[str] | None) -> str:
    if test_caps is None:  # no dataset yet: the test captures object.yaml declares
        try:
            from hoic.capture import load_object_yaml

            test_caps = list(load_object_yaml(Path("raw") / obj)["test_captures"])
        except Exception:  # noqa: BLE001 - only the message's example target
            test_caps = []
        test_caps = test_caps or ["test_000"]
    targets = [f"work/{obj}/dataset.npz"] + [str(test_reference(obj, c, cfg)) for c in test_caps]
    return (
        "missing: " + ", ".join(str(m) for m in missing) + "\n"
        f"--source kinematic needs the pipeline's references: run `snakemake -c2 {' '.join(targets)}` first"
    )


def refine_and_evaluate(policy: Path, obj: str, caps: list[str], cfg: dict, out: Path) -> dict:
    """Refine every test capture with ``policy`` as rule refine does and evaluate it as rule
    evaluate does (method hoic); means over the captures of the row and the refine summary."""
    from hoic.eval.evaluate import COLUMNS, evaluate_file
    from hoic.refine.offline import refine_file

    refine_kw = {k: v for k, v in cfg["refine"].items() if k != "live"}
    metrics_kw = dict(cfg["metrics"], iou_scale=IOU_SCALE)
    xml = Path("work") / obj / "object" / "object.xml"
    alignment = xml.parent / "object_from_true.json"
    rows, summaries = [], []
    for cap in caps:
        refined = out / cap / "refined.npz"
        t0 = time.time()
        summary = refine_file(
            test_reference(obj, cap, cfg),
            policy,
            xml,
            refined,
            table_height=cfg["package"]["table_height"],
            **refine_kw,
        )
        t1 = time.time()
        ev = evaluate_file(
            refined,
            Path("work") / obj / cap / "kinematic.npz",
            Path("raw") / obj / cap,
            xml.parent,
            out / cap / "eval_hoic.npz",
            method="hoic",
            alignment=alignment if alignment.is_file() else None,
            **metrics_kw,
        )
        print(
            f"  {cap}: {summary['frames']} frames refined in {t1 - t0:.0f} s ({summary['resets']} resets), "
            f"evaluated in {time.time() - t1:.0f} s"
        )
        rows.append(ev.row)
        summaries.append(summary)

    def mean(values) -> float:
        v = np.asarray([float(x) for x in values], float)
        return float(np.mean(v[np.isfinite(v)])) if np.isfinite(v).any() else float("nan")

    res = {
        "captures": float(len(caps)),
        "frames": float(sum(s["frames"] for s in summaries)),
        "reward": mean(s["mean_reward"] for s in summaries),
        "residual_force_n": mean(s["mean_residual_force"] for s in summaries),
    }
    for col in COLUMNS:
        if col not in ("method", "capture"):
            res[col] = mean(r[col] for r in rows)
    return res


def kinematic_report(args, cfg: dict, tmp: Path) -> None:
    """--source kinematic: train on work/<obj>/dataset.npz, refine + evaluate the test captures."""
    obj = args.object
    ds = Path(args.dataset) if args.dataset else Path("work") / obj / "dataset.npz"
    if not ds.is_file():
        sys.exit(missing_message(obj, cfg, [ds], None))
    ref = dataset.load(ds)
    caps = list(ref.test_captures)
    if not caps:
        sys.exit(f"{ds} lists no test captures (object.yaml test_captures): nothing to evaluate on")
    need = [Path("work") / obj / "object" / "object.xml"]
    for cap in caps:
        need += [
            test_reference(obj, cap, cfg),
            Path("work") / obj / cap / "kinematic.npz",
            Path("raw") / obj / cap,
        ]
    missing = [p for p in need if not p.exists()]
    if missing:
        sys.exit(missing_message(obj, cfg, missing, caps))
    if ref.source != cfg["package"]["source"]:
        print(
            f"note: {ds} was packaged from {ref.source!r} references, config.yaml's package.source is "
            f"{cfg['package']['source']!r} (the test captures follow config.yaml: "
            f"{test_reference(obj, caps[0], cfg)})"
        )
    out = Path(args.out) if args.out else tmp / "policy"
    print(
        f"dataset {ds} ({ref.num_frames} frames, {len(ref.clip_start)} clips, source {ref.source}), "
        f"profile {args.profile}"
    )
    t0 = time.time()
    summary = train(ds, out, config=cfg, profile=args.profile)
    seconds = time.time() - t0
    res = curve_keys(summary, read_curves(out), ref, seconds)
    work = out / "test_eval"
    print(f"refining and evaluating {', '.join(caps)} with the trained policy")
    trained = refine_and_evaluate(out / "exported" / "policy.pt", obj, caps, cfg, work / "trained")
    print("... and with the zero action")
    zero_pt = zero_policy(work / "zero_action", cfg)
    zero = refine_and_evaluate(zero_pt, obj, caps, cfg, work / "zero_action")
    res.update({f"eval_{k}": v for k, v in trained.items()})
    res.update({f"zero_policy_{k}": v for k, v in zero.items()})
    print(f"{'key':32s} {'trained':>12s} {'zero action':>12s}")
    for k, v in res.items():
        if k.startswith("zero_policy_"):
            continue
        z = res.get("zero_policy_" + k[len("eval_") :]) if k.startswith("eval_") else None
        print(f"{k:32s} {v:12.4g} {'' if z is None else f'{z:12.4g}':>12s}")
    OUT_KINEMATIC.parent.mkdir(parents=True, exist_ok=True)
    OUT_KINEMATIC.write_text(json.dumps(res, indent=1))
    print(f"wrote {OUT_KINEMATIC}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="a few iterations (< 60 s): checks the script")
    ap.add_argument(
        "--source",
        choices=("ground_truth", "kinematic"),
        default="ground_truth",
        help="ground_truth: the box's true references, evaluated on them (learning.json); kinematic: "
        "the pipeline's work/<obj>/dataset.npz, evaluated on its test captures (learning_kinematic.json)",
    )
    ap.add_argument("--object", default="box", help="--source kinematic: the pipeline object (default box)")
    ap.add_argument(
        "--dataset",
        default=None,
        help="a dataset.npz (default: the box ground truth; --source kinematic: work/<obj>/dataset.npz)",
    )
    ap.add_argument("--out", default=None, help="policy folder (default: a fresh temporary folder)")
    ap.add_argument("--profile", default="demo")
    args = ap.parse_args()
    if args.source == "ground_truth" and args.object != "box":
        ap.error("--object applies to --source kinematic (the ground-truth mode uses the box)")
    cfg = config_mod.load(Path(__file__).resolve().parent.parent / "config.yaml")
    tmp = tempfile.TemporaryDirectory()
    if args.quick:
        cfg = copy.deepcopy(cfg)
        cfg["train"]["profiles"]["quick"] = {"num_envs": 16, "num_steps_per_env": 16, "samples": 16 * 16 * 6}
        args.profile = "quick"
    if args.source == "kinematic":
        kinematic_report(args, cfg, Path(tmp.name))
        tmp.cleanup()
        return
    ds = Path(args.dataset) if args.dataset else box_ground_truth(OUT.parent / "learning", cfg)
    if ds is None or not ds.is_file():
        print(
            "no box captures with labels (snakemake -c2 work/box/validated.txt makes them): using the "
            "scripted demo clip instead; these numbers are NOT the learning report"
        )
        ds = Path(tmp.name) / "dataset.npz"
        dataset.save(demo_reference(Path(tmp.name) / "object", frames=90, clips=4), ds)
    out = Path(args.out) if args.out else Path(tmp.name) / "policy"
    t0 = time.time()
    summary = train(ds, out, config=cfg, profile=args.profile)
    seconds = time.time() - t0
    curves = read_curves(out)
    ref = dataset.load(ds)
    steps = 20 if args.quick else 150
    trained = evaluate(load_policy(out / "exported" / "policy.pt"), ref, cfg, steps=steps)
    zero = evaluate(None, ref, cfg, steps=steps)
    res = curve_keys(summary, curves, ref, seconds)
    res.update(
        {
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
    )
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
