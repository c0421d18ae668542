"""Imitation env throughput (issue: physics core), measured side by side in one run.

Keys written to benchmarks/out/env.json:

    env_samples_per_s            full rsl-rl VecEnv step (actions -> PD + wrench, 15 substeps,
                                 contacts, surface contact model QP, rewards, termination,
                                 resets, observation), all threads
    env_samples_per_s_per_core   the same divided by the stepping threads (= cores)
    raw_policy_steps_per_s       bare mj_step x 15 on the same model, same threads: the env
                                 block's start states and each substep's PD targets (ramped, as
                                 the env applies them) and wrenches replayed (so the same
                                 contacts), by the faster of the two bare steppers below
    env_vs_raw_ratio             env_samples_per_s / raw_policy_steps_per_s (wall clock)
    env_cpu_us_per_sample / raw_cpu_us_per_sample / env_vs_raw_cpu_ratio
                                 the same in CPU time of this process (all threads): not
                                 disturbed by other processes on a shared machine, but blind to
                                 a core idling while Python runs serially
    load_average_1min            how busy the machine was (os.getloadavg) when measured
    raw_thread_pool_policy_steps_per_s   Python thread pool of mj_step per substep with that
                                 substep's controls set (as the env's threads stepper ramps them)
    rollout_policy_steps_per_s   mujoco.rollout (ctrl + xfrc_applied, persistent MjData per
                                 thread) doing the same 15 substeps
    thread_pool_vs_rollout       thread pool / rollout speed (> 1: the thread pool is faster);
                                 the env's ``stepper`` config picks the faster (rollout here)
    rollout_held_targets_policy_steps_per_s   rollout replaying each step's final PD targets held
                                 over its substeps (how raw_policy_steps_per_s was measured before
                                 the ramped targets were replayed: not the env's physics)
    qp_median_us_100vars         contact-model QP (hoic.sim.qp.solve) at 100 variables
    osqp_median_us_100vars       OSQP on the same problems (from benchmarks/qp.py when present)
    qp_share_of_step             time in the contact model / time of the env step
    mem_mb_per_env               resident memory per env (MjData + buffers)
    num_envs, threads, contacts_per_env

``--parts`` prints, after the run, the wall time per step of the step's parts (the substeps and
read-out rollouts, sensor decoding, reward wiring, observation, PD targets, base controller,
termination tests and the rest).

Targets: env_samples_per_s_per_core >= 1800 (the paper: about 72 per core),
env_vs_raw_ratio >= 0.75, qp_share_of_step <= 0.1. The reference is the box ground truth packaged by
benchmarks/learning.py (benchmarks/out/learning/dataset.npz), else the pipeline's
work/box/dataset.npz, else the scripted demo clip (hoic.testing.demo).
"""

from __future__ import annotations

import argparse
import copy
import json
import os
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import mujoco
import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from hoic import config as config_mod  # noqa: E402
from hoic.learn import dataset  # noqa: E402
from hoic.learn.train import make_env  # noqa: E402
from hoic.sim import contact_model as cm  # noqa: E402
from hoic.sim import qp  # noqa: E402
from hoic.sim.vec_env import HOIVecEnv  # noqa: E402
from hoic.testing.demo import demo_reference  # noqa: E402

OUT = Path(__file__).parent / "out" / "env.json"


def rss_mb() -> float:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return float(line.split()[1]) / 1024.0
    return float("nan")


def _clock() -> np.ndarray:
    """(wall seconds, CPU seconds of this process over all its threads)."""
    return np.array([time.perf_counter(), time.process_time()])


def qp_medians(repeats: int) -> tuple[float, float]:
    """Median solve times (us) at 100 variables: benchmarks/qp.py's when it offers them."""
    try:
        sys.path.insert(0, str(Path(__file__).parent))
        import qp as qp_bench  # type: ignore

        return qp_bench.medians_100vars(repeats)
    except (ImportError, AttributeError):
        pass
    rng = np.random.default_rng(0)
    t_own, t_osqp = [], []
    for _ in range(repeats):
        J = rng.normal(size=(6, 100))
        b = rng.normal(size=6)
        q = rng.uniform(0, 0.1, 100)
        t0 = time.perf_counter()
        qp.solve(J, b, q)
        t1 = time.perf_counter()
        qp.solve_osqp(J, b, q)
        t2 = time.perf_counter()
        t_own.append(t1 - t0)
        t_osqp.append(t2 - t1)
    return float(np.median(t_own) * 1e6), float(np.median(t_osqp) * 1e6)


def warp_benchmark(ref, source: str, cfg: dict, args, steps: int) -> None:
    """The full env step on MuJoCo Warp: samples/s, and how much of the step is the device's
    physics (the rest - observation, rewards, the contact-model QP - runs on the host)."""
    t0 = time.perf_counter()
    env = make_env(ref, args.envs, 0, {**cfg["env"], "backend": "warp"}, cfg["rewards"], cfg["contact_model"])
    vec = HOIVecEnv(env, steps_per_iteration=24)
    rng = np.random.default_rng(0)
    acts = [
        torch.from_numpy(rng.normal(0.0, 0.1, (args.envs, env.num_actions)).astype(np.float32))
        for _ in range(steps)
    ]
    vec.step(acts[0])  # the first step compiles / loads the kernels
    setup_s = time.perf_counter() - t0
    phys = [0.0]
    orig = env.sim._step_warp

    def timed():
        t = time.perf_counter()
        orig()
        phys[0] += time.perf_counter() - t

    env.sim._step_warp = timed
    t = time.perf_counter()
    for a in acts:
        vec.step(a)
    wall = time.perf_counter() - t
    res = {
        "env_samples_per_s": steps * args.envs / wall,
        "physics_share_of_step": phys[0] / wall,
        "physics_samples_per_s": steps * args.envs / phys[0],
        "setup_and_first_step_s": setup_s,
        "num_envs": float(args.envs),
    }
    print(f"reference: {source}; {args.envs} worlds on {env.sim._warp.device}, {steps} policy steps")
    print(f"{'key':32s} {'value':>12s}")
    for k, v in res.items():
        print(f"{k:32s} {v:12.3f}")
    print("target (a GPU, 4096 worlds): env_samples_per_s >= 100000")
    out = OUT.parent / "env_warp.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({**res, "device": str(env.sim._warp.device)}, indent=1))
    env.close()


def part_times(env, vec, acts) -> None:
    """Wall time per policy step of each part of the env step (timers wrapped around the env's own
    calls; the rest of the step is the remainder), printed as a table."""
    from hoic.sim import observation as obs_mod

    spent: dict[str, float] = {}

    def timed(owner, name: str, label: str):
        f = getattr(owner, name)

        def g(*a, **k):
            t = time.perf_counter()
            try:
                return f(*a, **k)
            finally:
                spent[label] = spent.get(label, 0.0) + time.perf_counter() - t

        setattr(owner, name, g)
        return owner, name, f

    class _Rollout:  # the stepper's rollout: the substeps (nstep > 1) and the read-out (nstep = 1)
        def __init__(self, ro):
            self.ro = ro

        def rollout(self, *a, **k):
            label = "read-out rollout (steps, resets)" if k.get("nstep") == 1 else "substeps rollout"
            t = time.perf_counter()
            try:
                return self.ro.rollout(*a, **k)
            finally:
                spent[label] = spent.get(label, 0.0) + time.perf_counter() - t

    sim = env.sim
    undo = [
        timed(obs_mod, "action_to_control", "PD targets + compensation"),
        timed(env, "base_wrench", "base object controller"),
        timed(sim, "_assemble", "sensor decoding"),
        timed(env.rewards, "compute", "reward wiring (contact model, rewards)"),
        timed(env, "_deviation", "termination tests"),
        timed(env, "observe", "observation"),
    ]
    ro = getattr(sim, "_rollout", None)
    if ro is not None:
        sim._rollout = _Rollout(ro)
    t0 = time.perf_counter()
    for a in acts:
        vec.step(a)
    total = time.perf_counter() - t0
    if ro is not None:
        sim._rollout = ro
    for owner, name, f in undo:
        setattr(owner, name, f)
    n = len(acts)
    print(f"{'part of the env step':42s} {'ms/step':>8s}")
    for label, t in sorted(spent.items(), key=lambda kv: -kv[1]):
        print(f"{label:42s} {t / n * 1e3:8.3f}")
    print(f"{'rest (resets, adapter, step glue)':42s} {(total - sum(spent.values())) / n * 1e3:8.3f}")
    print(f"{'whole step':42s} {total / n * 1e3:8.3f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="short run (< 60 s)")
    ap.add_argument("--envs", type=int, default=64)
    ap.add_argument("--threads", type=int, default=0, help="0 = one per core")
    ap.add_argument("--profile", action="store_true", help="cProfile the env step, print the top")
    ap.add_argument("--parts", action="store_true", help="time the env step's parts (ms per step) after the run")
    ap.add_argument(
        "--backend",
        choices=["mujoco", "warp"],
        default="mujoco",
        help="warp: the MuJoCo Warp env (a GPU, else the CPU) at --envs worlds -> out/env_warp.json",
    )
    args = ap.parse_args()
    steps = 20 if args.quick else 60
    threads = args.threads or os.cpu_count() or 1
    cfg = config_mod.load(Path(__file__).resolve().parent.parent / "config.yaml")
    # the box references: the ground truth packaged by benchmarks/learning.py, else the pipeline's
    candidates = [
        (OUT.parent / "learning" / "dataset.npz", "box ground truth"),
        (Path("work/box/dataset.npz"), "box dataset of the pipeline"),
    ]
    found = [(p, name) for p, name in candidates if p.is_file()]
    tmp = tempfile.TemporaryDirectory()
    if found:
        ref, source = dataset.load(found[0][0]), f"{found[0][1]} ({found[0][0]})"
    else:
        ref, source = demo_reference(tmp.name, frames=90, clips=4), "scripted demo clip"

    if args.backend == "warp":
        warp_benchmark(ref, source, cfg, args, steps)
        tmp.cleanup()
        return
    mem0 = rss_mb()
    env = make_env(
        ref, args.envs, 0, {**cfg["env"], "num_threads": threads}, cfg["rewards"], cfg["contact_model"]
    )
    mem_per_env = (rss_mb() - mem0) / args.envs
    vec = HOIVecEnv(env, steps_per_iteration=24)
    rng = np.random.default_rng(0)
    # policy-like actions: small residuals around the reference, small compensation
    acts = [
        torch.from_numpy(rng.normal(0.0, 0.1, (args.envs, env.num_actions)).astype(np.float32))
        for _ in range(steps)
    ]

    # contact-model time inside the env step (wrapped, same call)
    qp_time = [0.0]
    orig = cm.surface_contact_model_batch

    def timed(*a, **k):
        t = time.perf_counter()
        r = orig(*a, **k)
        qp_time[0] += time.perf_counter() - t
        return r

    from mujoco import rollout

    # bare physics: the env's scene with its read-out sensors switched off (the env pays for them)
    m = copy.copy(env.model)
    m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_SENSOR
    n_sub = env.index.n_substeps
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    cspec = mujoco.mjtState.mjSTATE_CTRL | mujoco.mjtState.mjSTATE_XFRC_APPLIED
    datas = [mujoco.MjData(m) for _ in range(args.envs)]
    bounds = np.linspace(0, args.envs, threads + 1).astype(int)
    chunks = [datas[a:b] for a, b in zip(bounds[:-1], bounds[1:], strict=True)]
    contacts = []

    start_states: list[np.ndarray] = []
    controls: list[np.ndarray] = []  # (E, substeps, ncontrol) of every env step of the last env block

    def env_block() -> np.ndarray:
        start_states.clear()
        controls.clear()
        start_states.extend(env.sim.physics_state())
        cm.surface_contact_model_batch = timed
        dt = np.zeros(2)
        for a in acts:
            t0 = _clock()
            vec.step(a)
            dt += _clock() - t0
            contacts.append(env.frame.contact_valid.sum(axis=1).mean())
            controls.append(env.sim.control_sequence())
        cm.surface_contact_model_batch = orig
        return dt

    def run(job):
        ch, ctrl = job
        for d, seq in zip(ch, ctrl, strict=True):
            for c in seq:  # the substeps' controls
                mujoco.mj_setState(m, d, c, cspec)
                mujoco.mj_step(m, d)

    def raw_block(pool) -> np.ndarray:
        """Bare mj_step x n_substeps: the env block's start states and controls replayed."""
        for d, x in zip(datas, start_states, strict=True):
            mujoco.mj_setState(m, d, x, spec)
        dt = np.zeros(2)
        for c in controls:
            jobs = [(ch, c[a:b]) for ch, a, b in zip(chunks, bounds[:-1], bounds[1:], strict=True)]
            t0 = _clock()
            list(pool.map(run, jobs))
            dt += _clock() - t0
        return dt

    def rollout_block(ro, rd, held: bool = False) -> np.ndarray:
        """The same with mujoco.rollout (ctrl + xfrc_applied as the control vector); ``held``: each
        step's last substep's controls held over all its substeps."""
        state = np.stack(start_states)
        out = None
        dt = np.zeros(2)
        for c in controls:
            ctrl = np.repeat(c[:, -1:], n_sub, axis=1) if held else c
            t0 = _clock()
            out, _ = ro.rollout(m, rd, state, ctrl, control_spec=cspec, state=out)
            dt += _clock() - t0
            state = out[:, -1].copy()
        return dt

    # interleaved rounds: the machine is shared, so every ratio comes from neighbouring blocks
    for a in acts[:5]:
        vec.step(a)
    rounds = 2 if args.quick else 5
    t_env, t_raw, t_roll, t_held = [], [], [], []
    with ThreadPoolExecutor(threads) as pool, rollout.Rollout(nthread=threads) as ro:
        rd = [mujoco.MjData(m) for _ in range(threads)]
        for _ in range(rounds):
            t_env.append(env_block())
            t_raw.append(raw_block(pool))
            t_roll.append(rollout_block(ro, rd))
            t_held.append(rollout_block(ro, rd, held=True))
    c_env, c_raw, c_roll = (np.asarray(x)[:, 1] for x in (t_env, t_raw, t_roll))  # CPU seconds
    t_env, t_raw, t_roll, t_held = (np.asarray(x)[:, 0] for x in (t_env, t_raw, t_roll, t_held))  # wall s
    n = steps * args.envs
    env_sps = float(np.median(n / t_env))
    pool_sps = float(np.median(n / t_raw))
    roll_sps = float(np.median(n / t_roll))
    # raw = the faster bare stepper, round by round (the env must be compared with the best)
    t_best = np.minimum(t_raw, t_roll)
    raw_sps = float(np.median(n / t_best))
    ratio = float(np.median(t_best / t_env))
    pool_vs_roll = float(np.median(t_roll / t_raw))
    c_best = np.minimum(c_raw, c_roll)
    cpu_ratio = float(np.median(c_best / c_env))

    qp_us, osqp_us = qp_medians(200 if args.quick else 2000)
    res = {
        "env_samples_per_s": env_sps,
        "env_samples_per_s_per_core": env_sps / threads,
        "raw_policy_steps_per_s": raw_sps,
        "env_vs_raw_ratio": ratio,
        "env_cpu_us_per_sample": float(np.median(c_env) / n * 1e6),
        "raw_cpu_us_per_sample": float(np.median(c_best) / n * 1e6),
        "env_vs_raw_cpu_ratio": cpu_ratio,
        "raw_thread_pool_policy_steps_per_s": pool_sps,
        "rollout_policy_steps_per_s": roll_sps,
        "thread_pool_vs_rollout": pool_vs_roll,
        "rollout_held_targets_policy_steps_per_s": float(np.median(n / t_held)),
        "qp_median_us_100vars": qp_us,
        "osqp_median_us_100vars": osqp_us,
        "qp_share_of_step": qp_time[0] / float(t_env.sum()),
        "load_average_1min": os.getloadavg()[0],
        "mem_mb_per_env": mem_per_env,
        "num_envs": float(args.envs),
        "threads": float(threads),
        "contacts_per_env": float(np.mean(contacts)),
    }
    print(f"reference: {source}; {args.envs} envs, {threads} threads, {rounds} x {steps} policy steps")
    print(f"{'key':32s} {'value':>12s}")
    for k, v in res.items():
        print(f"{k:32s} {v:12.3f}")
    print("targets: env_samples_per_s_per_core >= 1800, env_vs_raw_ratio >= 0.75, qp_share_of_step <= 0.1")
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(res, indent=1))

    if args.parts:
        part_times(env, vec, acts)
    if args.profile:
        import cProfile
        import pstats

        pr = cProfile.Profile()
        pr.enable()
        for a in acts[: min(steps, 50)]:
            vec.step(a)
        pr.disable()
        pstats.Stats(pr).sort_stats("tottime").print_stats(20)
    env.close()
    tmp.cleanup()


if __name__ == "__main__":
    main()
