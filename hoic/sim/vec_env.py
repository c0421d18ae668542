"""Learner adapters of ``ImitationEnv``: rsl-rl's ``VecEnv`` and a gymnasium single env.

``HOIVecEnv`` follows rsl-rl 5.5.1's contract (``rsl_rl/env/vec_env.py``): observations are a
``TensorDict`` with the group ``"policy"`` (actor and critic both read it; train_cfg
``obs_groups = {"actor": ["policy"], "critic": ["policy"]}``), ``step`` returns
(obs, rewards (E,), dones (E,), extras) with ``extras["time_outs"]`` (time-outs, bootstrapped by
PPO) and ``extras["log"]`` (every reward term as ``"reward/<name>"``, every diagnostic as
``"env/<name>"``, means over the batch). Done envs are reset inside ``step`` (random start) and
the returned observation is the new episode's first.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import torch
from rsl_rl.env import VecEnv
from tensordict import TensorDict

from hoic.sim import rewards
from hoic.sim.env import ImitationEnv

REWARD_TERMS = rewards.TERMS + ("hand", "opose", "object", "mimic", "reward")


def log_key(name: str) -> str:
    return f"reward/{name}" if name in REWARD_TERMS else f"env/{name}"


class HOIVecEnv(VecEnv):
    """rsl-rl view of a batched ``ImitationEnv`` (CPU tensors).

    The reward curriculum follows the PPO iteration, counted here as
    ``first_iteration + steps // steps_per_iteration`` (rsl-rl calls ``step`` exactly
    ``num_steps_per_env`` times per iteration); set ``first_iteration`` when resuming. The base
    object controller's schedule follows ``iteration / total_iterations`` (``env.progress``)."""

    def __init__(
        self,
        env: ImitationEnv,
        cfg: dict | None = None,
        device: str = "cpu",
        steps_per_iteration: int = 24,
        first_iteration: int = 0,
        total_iterations: int | None = None,
    ):
        self.env = env
        self.total_iterations = total_iterations
        self.steps_per_iteration = steps_per_iteration
        self.first_iteration = first_iteration
        self._steps = 0
        self.num_envs = env.num_envs
        self.num_actions = env.num_actions
        self.max_episode_length = env.max_episode_steps
        self.device = device
        self.cfg = cfg or {}
        self.episode_length_buf = torch.zeros(self.num_envs, dtype=torch.long, device=device)
        self._obs = self._wrap(env.observe())

    def _wrap(self, obs: np.ndarray) -> TensorDict:
        return TensorDict({"policy": torch.from_numpy(obs).to(self.device)}, batch_size=[self.num_envs])

    def get_observations(self) -> TensorDict:
        return self._obs

    @property
    def iteration(self) -> int:
        return self.first_iteration + self._steps // self.steps_per_iteration

    def step(self, actions: torch.Tensor) -> tuple[TensorDict, torch.Tensor, torch.Tensor, dict]:
        self.env.rewards.iteration = self.iteration
        if self.total_iterations:
            self.env.progress = min(self.iteration / self.total_iterations, 1.0)
        self._steps += 1
        res = self.env.step(actions.detach().cpu().numpy().astype(np.float64))
        done = res.terminated | res.truncated
        # rsl-rl may randomise episode_length_buf (init_at_random_ep_len): honour it as the clock
        self.episode_length_buf += 1
        over = self.episode_length_buf.cpu().numpy() >= self.max_episode_length
        truncated = res.truncated | (over & ~res.terminated)
        done = done | truncated
        ids = np.flatnonzero(done)
        self.env.reset(ids)
        self.episode_length_buf[torch.from_numpy(ids)] = 0
        self._obs = self._wrap(self.env.observe())
        means = np.stack(list(res.terms.values())).mean(axis=1)  # one reduction, not one per term
        log = {log_key(k): float(m) for k, m in zip(res.terms, means, strict=True)}
        log["env/terminated"] = float(res.terminated.mean())
        log["env/time_outs"] = float(truncated.mean())
        log["env/diverged"] = float(res.diverged.mean())
        extras = {
            "time_outs": torch.from_numpy(truncated).to(self.device),
            "log": log,
        }
        rew = torch.from_numpy(res.reward.astype(np.float32)).to(self.device)
        return self._obs, rew, torch.from_numpy(done).to(self.device).long(), extras

    def close(self) -> None:
        self.env.close()


class HOIGymEnv(gym.Env):
    """gymnasium single env over an ``ImitationEnv`` with one instance (no automatic reset)."""

    metadata = {"render_modes": []}

    def __init__(self, env: ImitationEnv):
        if env.num_envs != 1:
            raise ValueError("HOIGymEnv wraps an ImitationEnv with num_envs = 1")
        self.env = env
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (env.obs_dim,), np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (env.num_actions,), np.float32)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is not None:
            self.env.rng = np.random.default_rng(seed)
        if options and "frame" in options:
            self.env.reset_to([0], [int(options["frame"])])
        else:
            self.env.reset()
        return self.env.observe()[0], {"frame": int(self.env.frame_idx[0])}

    def step(self, action):
        res = self.env.step(np.asarray(action, float)[None])
        info = {k: float(v[0]) for k, v in res.terms.items()}
        info["frame"] = int(self.env.frame_idx[0])
        info["diverged"] = bool(res.diverged[0])
        return (
            self.env.observe()[0],
            float(res.reward[0]),
            bool(res.terminated[0]),
            bool(res.truncated[0]),
            info,
        )

    def close(self) -> None:
        self.env.close()
