"""PPO training stage (hoic/learn/train.py): a tiny real rsl-rl run, checkpoint -> resume round trip, the
exported policy (with its observation normaliser), config kept unchanged."""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest
import torch
import yaml

from hoic import config as config_mod
from hoic.learn import dataset
from hoic.learn.train import latest_checkpoint, load_checkpoint, load_policy, make_env, rsl_rl_config, train
from hoic.testing.demo import demo_reference


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    root = tmp_path_factory.mktemp("train")
    ref = demo_reference(root / "object", frames=20, clips=2)
    dataset.save(ref, root / "dataset.npz")
    cfg = {
        "seed": 0,
        **{k: config_mod.section_defaults(k) for k in ("env", "rewards", "contact_model", "train")},
    }
    cfg["train"]["profiles"]["tiny"] = {
        "num_envs": 4,
        "num_steps_per_env": 8,
        "samples": 4 * 8 * 2,
        "curriculum_iterations": 7,
    }
    cfg["train"]["profile"] = "tiny"
    cfg["train"]["save_interval"] = 1
    cfg["train"]["network"]["actor_hidden_dims"] = [32]
    cfg["train"]["network"]["critic_hidden_dims"] = [32]
    cfg["env"]["num_threads"] = 1
    return root, cfg


def test_train_resume_export_round_trip(tiny):
    root, cfg = tiny
    out = root / "policy"
    before = copy.deepcopy(cfg)
    s1 = train(root / "dataset.npz", out, config=cfg, threads=1)
    assert cfg == before  # rsl-rl edits the dict it gets: it got a copy
    assert yaml.safe_load((out / "config.yaml").read_text()) == before
    assert s1["iterations"] == 2 and s1["resumed_from"] == 0 and s1["samples"] == 64
    assert latest_checkpoint(out)[1] == 1
    spec = json.loads((out / "env_spec.json").read_text())
    assert spec["rewards"]["curriculum"]["iterations"] == 7  # the profile's compressed schedule
    assert spec["obs_dim"] == 614 and spec["num_actions"] == 32
    assert (out / "curve.png").stat().st_size > 1000
    assert (out / "exported" / "policy.pt").is_file()
    ck1 = torch.load(out / "model_1.pt", weights_only=True)

    # a larger budget re-run continues from model_1.pt (as after a kill)
    cfg2 = copy.deepcopy(cfg)
    cfg2["train"]["profiles"]["tiny"]["samples"] = 4 * 8 * 4
    s2 = train(root / "dataset.npz", out, config=cfg2, threads=1)
    assert s2["resumed_from"] == 2 and s2["samples_this_run"] == 64
    assert latest_checkpoint(out)[1] == 3
    ck3 = torch.load(out / "model_3.pt", weights_only=True)
    # resumed, not restarted: the normaliser kept counting the first run's samples
    n1 = ck1["actor_state_dict"]["obs_normalizer.count"]
    n3 = ck3["actor_state_dict"]["obs_normalizer.count"]
    assert n1 > 0 and n3 == 2 * n1
    # nothing left to do: a re-run only exports again
    assert train(root / "dataset.npz", out, config=cfg2, threads=1)["samples_this_run"] == 0

    # the exported policy = the checkpoint's actor with its running observation normalisation
    policy = load_policy(out / "exported" / "policy.pt")
    ref = dataset.load(root / "dataset.npz")
    env = make_env(ref, 2, 0, cfg["env"], cfg["rewards"], cfg["contact_model"])
    obs = torch.from_numpy(env.observe())
    act = policy(obs)
    assert act.shape == (2, env.num_actions)
    sd = ck3["actor_state_dict"]
    x = (obs - sd["obs_normalizer._mean"]) / (sd["obs_normalizer._std"] + 1e-2)
    expect = torch.nn.functional.linear(x, sd["mlp.0.weight"], sd["mlp.0.bias"])
    expect = torch.nn.functional.linear(torch.nn.functional.elu(expect), sd["mlp.2.weight"], sd["mlp.2.bias"])
    torch.testing.assert_close(act, expect, atol=1e-5, rtol=1e-5)
    assert not torch.equal(sd["obs_normalizer._mean"], torch.zeros_like(sd["obs_normalizer._mean"]))
    res = env.step(np.clip(act.detach().numpy(), -1, 1))
    assert np.isfinite(res.reward).all()

    # a checkpoint cut off by a kill is skipped: resume from the one before
    (out / "model_4.pt").write_bytes((out / "model_3.pt").read_bytes()[:100])
    cfg2["train"]["profiles"]["tiny"]["samples"] = 4 * 8 * 5
    s3 = train(root / "dataset.npz", out, config=cfg2, threads=1)
    assert s3["resumed_from"] == 4 and s3["samples_this_run"] == 32

    # a new dataset (the tracker or the object model changed) is a new run: never resumed
    ref2 = demo_reference(root / "object2", frames=24, clips=2)
    dataset.save(ref2, root / "dataset2.npz")
    s4 = train(root / "dataset2.npz", out, config=cfg2, threads=1)
    assert s4["resumed_from"] == 0 and s4["samples_this_run"] == 4 * 8 * 5
    assert latest_checkpoint(out)[1] == 4 and len(list(out.glob("events.out.tfevents.*"))) == 1
    # ... and neither are other rewards
    cfg3 = copy.deepcopy(cfg2)
    cfg3["rewards"]["weights"]["pose"] = 0.3
    assert train(root / "dataset2.npz", out, config=cfg3, threads=1)["resumed_from"] == 0


def _assert_same(a, b, where=""):
    """Nested dicts / lists of tensors and numbers equal (state dicts, optimizer states)."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and sorted(map(str, a)) == sorted(map(str, b)), where
        for k in a:
            _assert_same(a[k], b[k], f"{where}.{k}")
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _assert_same(x, y, f"{where}[{i}]")
    elif isinstance(a, torch.Tensor):
        assert torch.equal(a, b), where
    else:
        assert a == b, where


def test_load_checkpoint_restores_what_rsl_rl_load_restores(tiny):
    """The weights_only reader puts back exactly the state rsl-rl's OnPolicyRunner.load does."""
    from rsl_rl.runners import OnPolicyRunner

    from hoic.sim.vec_env import HOIVecEnv

    root, cfg = tiny
    out = root / "policy_load"
    train(root / "dataset.npz", out, config=cfg, threads=1)
    path = out / "model_1.pt"

    def runner():
        ref = dataset.load(root / "dataset.npz")
        env = make_env(ref, 4, 0, cfg["env"], cfg["rewards"], cfg["contact_model"])
        vec = HOIVecEnv(env, cfg=copy.deepcopy(cfg["env"]), steps_per_iteration=8, total_iterations=2)
        return OnPolicyRunner(vec, rsl_rl_config(copy.deepcopy(cfg["train"]), 8), device="cpu")

    theirs, ours = runner(), runner()
    theirs.load(str(path))  # rsl-rl's own reader (weights_only=False): our own file, trusted here
    load_checkpoint(ours, path)
    _assert_same(theirs.alg.save(), ours.alg.save())
    assert ours.alg.learning_rate == theirs.alg.learning_rate
    assert ours.current_learning_iteration == theirs.current_learning_iteration == 1
    ck = torch.load(path, weights_only=True)
    _assert_same(ck["actor_state_dict"], ours.alg.save()["actor_state_dict"])


def test_train_seed_is_the_training_runs_own(tiny):
    """train.seed re-draws the training alone; null means the top-level seed (the same run as its number)."""
    root, cfg = tiny

    def first_weights(name, seed):
        c = copy.deepcopy(cfg)
        c["train"]["profiles"]["tiny"]["samples"] = 4 * 8  # one iteration
        c["train"]["seed"] = seed
        train(root / "dataset.npz", root / name, config=c, threads=1)
        return torch.load(root / name / "model_0.pt", weights_only=True)["actor_state_dict"]

    default, same, other = first_weights("s_null", None), first_weights("s_0", 0), first_weights("s_3", 3)
    _assert_same(default, same)
    assert not torch.equal(default["mlp.0.weight"], other["mlp.0.weight"])
    # the pipeline's section gives training the resolved seed (its rule re-runs on a change, not synth's)
    assert config_mod.train_config({**cfg, "seed": 4})["train"]["seed"] == 4
    assert config_mod.train_config({**cfg, "train": {**cfg["train"], "seed": 2}})["train"]["seed"] == 2


def test_rsl_rl_config_matches_the_sections():
    cfg = config_mod.section_defaults("train")
    rc = rsl_rl_config(cfg, 24)
    assert rc["num_steps_per_env"] == 24 and rc["obs_groups"]["actor"] == ["policy"]
    assert rc["actor"]["hidden_dims"] == cfg["network"]["actor_hidden_dims"]
    assert rc["actor"]["obs_normalization"] and rc["critic"]["obs_normalization"]
    assert rc["algorithm"]["learning_rate"] == cfg["ppo"]["learning_rate"]
    with pytest.raises(ValueError, match="profile 'nope'"):
        train("x.npz", "/nonexistent", config={"train": cfg}, profile="nope")
