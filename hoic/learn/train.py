"""Per-object PPO training (Sec. 3.1, 4.1) with rsl-rl's ``OnPolicyRunner`` (not forked).

Output folder (``work/<obj>/policy/``)::

    config.yaml          the configuration sections this policy was trained with (hoic.config.train_config)
    env_spec.json        what a user of the policy needs: obs/action sizes and layout, fps, paths
    model_<it>.pt        rsl-rl checkpoints (actor, critic with running observation
                         normalisation, optimizer), every ``save_interval`` iterations + the last
    events.out.tfevents.*  tensorboard logs (rsl-rl's Logger: Train/*, Loss/*, reward/*, env/*)
    curve.png            total reward and every reward term per iteration
    summary.json         iterations, samples, seconds, last-iteration reward terms
    exported/policy.pt   TorchScript policy: obs (B, obs_dim) float32 -> mean action (B, A),
                         the running observation normaliser included; clip to [-1, 1] (the env does)

Re-running after a kill resumes from the newest ``model_<it>.pt`` (weights, normaliser,
optimizer and learning rate; read with ``torch.load(weights_only=True)``, ``load_checkpoint``:
a file that would need arbitrary unpickling is an error naming it), continuing at iteration
it + 1 until the profile's budget (a larger budget continues too). ``run.json`` holds the run's
fingerprint (the dataset's bytes and the configuration that shapes training, the budget left
out): checkpoints of a different run (a new dataset after the tracker or object model changed,
other rewards or network) are never resumed; they are deleted with that run's logs and training
starts afresh.
"""

from __future__ import annotations

import copy
import json
import logging
import math
import os
import re
import time
from pathlib import Path

import numpy as np
import torch
import yaml

from hoic import atomic, hand
from hoic import config as config_mod
from hoic.capture import CaptureError, write_json
from hoic.learn import dataset
from hoic.sim import observation as obs_mod
from hoic.sim.env import ImitationEnv
from hoic.sim.vec_env import HOIVecEnv

log = logging.getLogger(__name__)
CHECKPOINT_RE = re.compile(r"^model_(\d+)\.pt$")


def rsl_rl_config(cfg: dict, num_steps_per_env: int) -> dict:
    """rsl-rl 5.5.1's train_cfg dict from the ``train`` section (a fresh dict every call)."""
    ppo = cfg["ppo"]
    net = cfg["network"]
    return {
        "num_steps_per_env": int(num_steps_per_env),
        "save_interval": int(cfg["save_interval"]),
        "check_for_nan": True,
        "logger": "tensorboard",
        "obs_groups": {"actor": ["policy"], "critic": ["policy"]},
        "algorithm": {
            "class_name": "rsl_rl.algorithms:PPO",
            "learning_rate": float(ppo["learning_rate"]),
            "num_learning_epochs": int(ppo["num_learning_epochs"]),
            "num_mini_batches": int(ppo["num_mini_batches"]),
            "clip_param": float(ppo["clip_param"]),
            "gamma": float(ppo["gamma"]),
            "lam": float(ppo["lam"]),
            "value_loss_coef": float(ppo["value_loss_coef"]),
            "entropy_coef": float(ppo["entropy_coef"]),
            "max_grad_norm": float(ppo["max_grad_norm"]),
            "use_clipped_value_loss": True,
            "schedule": ppo["schedule"],
            "desired_kl": float(ppo["desired_kl"]),
        },
        "actor": {
            "class_name": "hoic.learn.prior:ResidualPriorMLPModel",  # rsl-rl's MLPModel + the prior
            "residual_prior": float(net.get("residual_prior", 0.0)),
            "residual_prior_dims": hand.NUM_DOF,  # the hand's PD residuals, not the compensation wrench
            "hidden_dims": list(net["actor_hidden_dims"]),
            "activation": net["activation"],
            "obs_normalization": bool(net["obs_normalization"]),
            "distribution_cfg": {
                "class_name": "rsl_rl.modules:GaussianDistribution",
                "init_std": float(net["init_std"]),
                "std_type": "log",
            },
        },
        "critic": {
            "class_name": "rsl_rl.models:MLPModel",
            "hidden_dims": list(net["critic_hidden_dims"]),
            "activation": net["activation"],
            "obs_normalization": bool(net["obs_normalization"]),
        },
    }


def budget(profile: dict) -> tuple[int, int, int]:
    """(num_envs, num_steps_per_env, iterations) of a profile's sample budget."""
    per_it = profile["num_envs"] * profile["num_steps_per_env"]
    return profile["num_envs"], profile["num_steps_per_env"], max(1, math.ceil(profile["samples"] / per_it))


def checkpoints(out_dir: str | os.PathLike) -> list[tuple[Path, int]]:
    """rsl-rl checkpoints model_<it>.pt of ``out_dir``, newest first."""
    found = [
        (int(m.group(1)), p) for p in Path(out_dir).glob("model_*.pt") if (m := CHECKPOINT_RE.match(p.name))
    ]
    return [(p, it) for it, p in sorted(found, reverse=True)]


def latest_checkpoint(out_dir: str | os.PathLike) -> tuple[Path, int] | None:
    found = [
        (int(m.group(1)), p) for p in Path(out_dir).glob("model_*.pt") if (m := CHECKPOINT_RE.match(p.name))
    ]
    if not found:
        return None
    it, path = max(found)
    return path, it


def run_fingerprint(dataset_path: str | os.PathLike, config: dict, profile: str, seed: int) -> str:
    """sha256 of the dataset file and of the configuration that shapes a training run; the sample
    budget and bookkeeping (save_interval, torch_threads) are left out so that a larger budget
    resumes."""
    import hashlib

    h = hashlib.sha256()
    with open(dataset_path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    tcfg = copy.deepcopy(config["train"])
    prof = {k: v for k, v in tcfg["profiles"][profile].items() if k != "samples"}
    for k in ("profiles", "profile", "save_interval", "torch_threads", "seed"):  # the seed used is below
        tcfg.pop(k, None)
    # how the steps are computed, not what they compute: not part of the run's key
    env_cfg = {k: v for k, v in config["env"].items() if k not in ("num_threads", "stepper", "qp_device")}
    shaped = {
        "seed": seed,
        "profile": prof,
        "train": tcfg,
        "env": env_cfg,
        "rewards": config.get("rewards"),
        "contact_model": config.get("contact_model"),
    }
    h.update(json.dumps(shaped, sort_keys=True, default=str).encode())
    return h.hexdigest()


def _discard_other_run(out: Path, fingerprint: str) -> None:
    """Delete checkpoints and logs in ``out`` that a different run left (module docstring)."""
    run = out / "run.json"
    old = json.loads(run.read_text()).get("fingerprint") if run.is_file() else None
    stale = [p for p, _ in checkpoints(out)] + list(out.glob("events.out.tfevents.*"))
    if old != fingerprint and stale:
        log.warning(
            "%s: %d checkpoint/log files of a different training run (dataset or configuration "
            "changed) deleted; training starts afresh",
            out,
            len(stale),
        )
        for p in stale:
            p.unlink()
        (out / "summary.json").unlink(missing_ok=True)
    write_json(run, {"fingerprint": fingerprint})


def make_env(
    reference: dataset.Reference,
    num_envs: int,
    seed: int,
    env_cfg: dict,
    rewards_cfg: dict,
    contact_model_cfg: dict,
    env_class: type[ImitationEnv] = ImitationEnv,
    **overrides,
) -> ImitationEnv:
    """The imitation env from config sections (``overrides`` e.g. terminate=False; ``env_class`` a
    subclass such as refinement's streaming-window env)."""
    return env_class(
        reference,
        num_envs=num_envs,
        seed=seed,
        **env_cfg,
        rewards=rewards_cfg,
        contact_model=contact_model_cfg,
        **overrides,
    )


def env_spec(env: ImitationEnv, reference: dataset.Reference, env_cfg: dict) -> dict:
    return {
        "obs_dim": env.obs_dim,
        "num_actions": env.num_actions,
        "action_layout": ["root_position"] * 3
        + ["root_rotation"] * 3
        + ["finger"] * 20
        + (["force"] * 3 + ["torque"] * 3 if env.compensation else []),
        "action_scales": env.action_scales,
        "future_frames": env.future_frames,
        "root_rotation": env.root_rotation,
        "fps": reference.fps,
        "object_xml": reference.object_xml,
        "table_height": reference.table_height,
        "observation_size_check": obs_mod.observation_size(env.future_frames, env.root_rotation),
        "env": env_cfg,
    }


def train(
    dataset_path: str | os.PathLike,
    out_dir: str | os.PathLike,
    *,
    config: dict,
    profile: str | None = None,
    seed: int | None = None,
    threads: int | None = None,
) -> dict:
    """Train (or resume) the object's policy; returns the summary written to summary.json.

    Args:
        dataset_path: work/<obj>/dataset.npz.
        out_dir: work/<obj>/policy.
        config: the whole validated pipeline configuration (sections env, rewards,
            contact_model, train); saved unchanged as config.yaml, rsl-rl gets a deep copy.
        profile: overrides ``train.profile`` ("demo" | "paper" | any defined).
        seed: overrides ``train.seed`` (whose null means the top-level ``seed``).
        threads: cores to use where the config says 0 (default: all of the machine's).
    """
    from rsl_rl.runners import OnPolicyRunner

    tcfg = config["train"]
    name = profile or tcfg["profile"]
    if name not in tcfg["profiles"]:
        raise ValueError(f"train profile {name!r} is not defined (known: {sorted(tcfg['profiles'])})")
    ref = dataset.load(dataset_path)  # checked before anything is written (errors name the file)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    prof = tcfg["profiles"][name]
    num_envs, steps, iterations = budget(prof)
    rewards_cfg = copy.deepcopy(config.get("rewards"))
    if rewards_cfg is not None and "curriculum_iterations" in prof:  # the profile's own schedule
        rewards_cfg.setdefault("curriculum", {})["iterations"] = int(prof["curriculum_iterations"])
    seed = config_mod.train_seed(config) if seed is None else int(seed)

    # seed every random stream; threads = cores for torch, as for the simulation
    torch.manual_seed(seed)
    np.random.seed(seed)
    cores = threads or os.cpu_count() or 1
    torch.set_num_threads(tcfg["torch_threads"] or cores)
    env_cfg = {**config["env"], "num_threads": config["env"]["num_threads"] or cores}

    _discard_other_run(out, run_fingerprint(dataset_path, config, name, seed))

    # environment
    env = make_env(ref, num_envs, seed, env_cfg, rewards_cfg, config.get("contact_model"))
    vec = HOIVecEnv(
        env, cfg=copy.deepcopy(config["env"]), steps_per_iteration=steps, total_iterations=iterations
    )
    write_json(out / "env_spec.json", {**env_spec(env, ref, config["env"]), "rewards": rewards_cfg})
    _write_yaml(out / "config.yaml", config)

    # runner, resumed from the newest checkpoint when one exists
    runner = OnPolicyRunner(vec, rsl_rl_config(copy.deepcopy(tcfg), steps), log_dir=str(out), device="cpu")
    _start_at_reference(runner, env, tcfg["network"]["init_std_force"], tcfg["network"]["init_std_torque"])
    start = 0
    for path, it in checkpoints(out):  # newest first; a file cut off by the kill is skipped
        try:
            load_checkpoint(runner, path)
        except CaptureError:  # not a plain checkpoint: never unpickled, never skipped silently
            raise
        except Exception as e:  # noqa: BLE001 - torch raises several types for a truncated file
            log.warning("%s: unreadable checkpoint (%s), trying an older one", path, e)
            continue
        start = it + 1
        runner.current_learning_iteration = start
        vec.first_iteration = start  # the reward curriculum continues where it stopped
        log.info("resuming from %s (iteration %d of %d)", path, start, iterations)
        break
    t0 = time.time()
    if start < iterations:
        log.info(
            "profile %s: %d envs x %d steps x %d iterations = %.2e samples",
            name,
            num_envs,
            steps,
            iterations - start,
            num_envs * steps * (iterations - start),
        )
        runner.learn(num_learning_iterations=iterations - start)
    seconds = time.time() - t0

    # export (TorchScript with the observation normaliser) and the training curve
    runner.export_policy_to_jit(str(out / "exported"), filename=".policy.pt.tmp")
    os.replace(out / "exported" / ".policy.pt.tmp", out / "exported" / "policy.pt")
    curves = read_curves(out)
    plot_curves(curves, out / "curve.png")
    summary = {
        "profile": name,
        "iterations": iterations,
        "resumed_from": start,
        "samples": iterations * num_envs * steps,
        "samples_this_run": (iterations - start) * num_envs * steps,
        "seconds_this_run": seconds,
        "samples_per_s": (iterations - start) * num_envs * steps / max(seconds, 1e-9),
        "last": {k: float(v[-1][1]) for k, v in curves.items() if v},
    }
    write_json(out / "summary.json", summary)
    env.close()
    return summary


def load_checkpoint(runner, path: str | os.PathLike) -> dict | None:
    """Restore an rsl-rl checkpoint model_<it>.pt into ``runner`` as ``OnPolicyRunner.load``
    does (actor and critic with their observation normalisers, optimizer and learning rate, the
    iteration; ``PPO.load``), but read with ``torch.load(weights_only=True)``: rsl-rl's own load
    unpickles with weights_only=False, which runs whatever code a crafted file holds. A file that
    is not plain tensors and containers is a CaptureError naming it; a truncated or otherwise
    unreadable one raises torch's error (the caller tries an older checkpoint). Returns the
    checkpoint's ``infos``."""
    import pickle

    path = Path(path)
    try:
        loaded = torch.load(path, weights_only=True, map_location=runner.device)
    except pickle.UnpicklingError as e:
        if not str(e).startswith("Weights only load failed"):
            raise
        unsafe = _unsafe_globals(path)
        raise CaptureError(
            [
                f"{path}: not a plain rsl-rl checkpoint: torch.load(weights_only=True) refuses it"
                f"{f' (it references {unsafe})' if unsafe else ''}; loading it would run code from the "
                "file. Delete it (training resumes from an older checkpoint, or starts afresh)."
            ]
        ) from None
    if not isinstance(loaded, dict):
        raise ValueError(f"{path}: not an rsl-rl checkpoint (a {type(loaded).__name__}, not a dict)")
    if runner.alg.load(loaded, None, True):
        runner.current_learning_iteration = loaded["iter"]
    return loaded.get("infos")


def _unsafe_globals(path: Path) -> list[str]:
    try:
        return sorted(torch.serialization.get_unsafe_globals_in_checkpoint(path))
    except Exception:  # noqa: BLE001 - a legacy (non-zip) file: no list, the refusal stands
        return []


def _start_at_reference(runner, env: ImitationEnv, force_std: float, torque_std: float) -> None:
    """Initial policy = the reference: the actor's output layer is scaled down (x 0.01) so the
    first mean actions are ~0 (PD targets on the reference, no compensation) instead of an
    untrained network's random residuals, and the compensation force / torque dims get their own
    exploration noise (a 21 g box weighs 0.2 N against the 2.5 N force scale, and 0.125 N m
    spins it through the 1 rad termination in a few steps). A resumed checkpoint overwrites
    both."""
    policy = runner.alg.get_policy()
    last = [m for m in policy.mlp.modules() if isinstance(m, torch.nn.Linear)][-1]
    with torch.no_grad():
        last.weight.mul_(0.01)
        last.bias.zero_()
        if env.compensation:
            policy.distribution.log_std_param[26:29] = math.log(force_std)
            policy.distribution.log_std_param[29:32] = math.log(torque_std)


# The sections a policy's simulation must have as in its training: the policy bundle (policy/config.yaml
# beside exported/) gives them to refine, live, the CLI and the ablation stage alike.
POLICY_SECTIONS = ("env", "rewards", "contact_model")


def policy_config(policy: str | os.PathLike) -> dict:
    """The ``env`` / ``rewards`` / ``contact_model`` sections an exported policy
    (``<policy folder>/exported/policy.pt``) was trained with: its folder's config.yaml, written by
    ``train`` from the validated configuration. Errors (CaptureError) name the file."""
    path = Path(policy).parent.parent / "config.yaml"
    if not path.is_file():
        raise CaptureError(
            [f"{path}: missing: the configuration policy {policy} was trained with (re-run its training)"]
        )
    saved = yaml.safe_load(path.read_text())
    missing = [
        k for k in POLICY_SECTIONS if not isinstance(saved, dict) or not isinstance(saved.get(k), dict)
    ]
    if missing:
        raise CaptureError(
            [f"{path}: no section(s) {', '.join(missing)} (written by an older version: re-train)"]
        )
    return {k: saved[k] for k in POLICY_SECTIONS}


def load_policy(path: str | os.PathLike) -> torch.jit.ScriptModule:
    """The exported policy: ``policy(obs)`` with obs (B, obs_dim) float32 -> actions (B, A)."""
    return torch.jit.load(str(path), map_location="cpu").eval()


def read_curves(out_dir: str | os.PathLike) -> dict[str, list[tuple[int, float]]]:
    """Scalars of the tensorboard logs in ``out_dir``: tag -> [(iteration, value)] (later
    runs of a resumed training overwrite the same iteration)."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    curves: dict[str, dict[int, float]] = {}
    for f in sorted(Path(out_dir).glob("events.out.tfevents.*"), key=lambda p: p.stat().st_mtime):
        acc = EventAccumulator(str(f), size_guidance={"scalars": 0})
        acc.Reload()
        for tag in acc.Tags()["scalars"]:
            series = curves.setdefault(tag, {})
            for ev in acc.Scalars(tag):
                series[ev.step] = ev.value
    return {tag: sorted(s.items()) for tag, s in curves.items()}


def plot_curves(curves: dict, path: str | os.PathLike) -> None:
    """curve.png: per-step total reward and every reward term, episode return, residual force."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    terms = sorted(t for t in curves if t.startswith("reward/"))
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.5))
    colors = plt.get_cmap("tab20").colors
    for i, t in enumerate(terms):
        it, v = zip(*curves[t], strict=True) if curves[t] else ((), ())
        total = t == "reward/reward"
        axes[0].plot(
            it, v, color="k" if total else colors[i % 20], lw=2.5 if total else 1.0, label=t.split("/", 1)[1]
        )
    axes[0].set_title("reward terms (mean per step)")
    axes[0].legend(fontsize=7, ncol=2)
    if curves.get("Train/mean_reward"):
        axes[1].plot(*zip(*curves["Train/mean_reward"], strict=True))
    axes[1].set_title("episode return (Train/mean_reward)")
    for tag, label in (
        ("env/residual_force", "residual force"),
        ("env/compensation_force", "compensation force"),
    ):
        if curves.get(tag):
            axes[2].plot(*zip(*curves[tag], strict=True), label=label)
    axes[2].set_title("mean force on the object (N)")
    axes[2].legend()
    for ax in axes:
        ax.set_xlabel("iteration")
    fig.tight_layout()
    with atomic.atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=90)
    plt.close(fig)


def _write_yaml(path: Path, data: dict) -> None:
    atomic.write_text(path, yaml.safe_dump(data, sort_keys=False))


def summary_json(path: str | os.PathLike) -> dict:
    return json.loads(Path(path).read_text())
