"""Refinement (hoic/refine/offline.py): a tiny real PPO policy rolled over a kinematic sequence, offline and
streaming (the same output bit for bit, N-frame delay), resets on divergence and drift, the
refined.npz contract of the evaluation and recording stages, bad input; ablation variants."""

from __future__ import annotations

import numpy as np
import pytest

from hoic import config as config_mod
from hoic.capture import CaptureError, save_npz
from hoic.eval import ablation
from hoic.eval.evaluate import load_trajectory
from hoic.learn import dataset
from hoic.learn.train import train
from hoic.refine import offline as refine
from hoic.testing.demo import BOX_MASS, demo_motion, demo_reference

SECTIONS = ("env", "rewards", "contact_model")


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """A demo box scene and a policy trained for two PPO iterations (the real stage, tiny budget)."""
    root = tmp_path_factory.mktemp("refine")
    ref = demo_reference(root / "object", frames=30, clips=2)
    dataset.save(ref, root / "dataset.npz")
    cfg = {"seed": 0, **{k: config_mod.section_defaults(k) for k in (*SECTIONS, "train")}}
    cfg["train"]["profiles"]["tiny"] = {"num_envs": 4, "num_steps_per_env": 8, "samples": 64}
    cfg["train"]["profile"] = "tiny"
    cfg["train"]["network"]["actor_hidden_dims"] = [32]
    cfg["train"]["network"]["critic_hidden_dims"] = [32]
    cfg["env"]["num_threads"] = 1
    train(root / "dataset.npz", root / "policy", config=cfg, threads=1)
    return root, cfg


@pytest.fixture(scope="module")
def tiny_n1(tiny):
    """The same with N = 1 future frame (the shortest streaming window, frames t-1 .. t+2)."""
    root, cfg = tiny
    cfg = {**cfg, "env": {**cfg["env"], "future_frames": 1}}
    train(root / "dataset.npz", root / "policy_n1", config=cfg, threads=1)
    return root, cfg


def _kwargs(cfg, **over):
    kw = dict(table_height=0.0, **{k: cfg[k] for k in SECTIONS})
    kw.update(over)
    return kw


def _motion(frames=40, jump_at=None):
    """The demo clip with tracker-like jitter; optionally the object jumps 15 cm (a tracking error)."""
    h, o = demo_motion(frames)
    rng = np.random.default_rng(3)
    h = h.copy()
    h[:, :3] += rng.normal(0.0, 0.001, (frames, 3))
    h[:, 6:] += rng.normal(0.0, 0.01, (frames, 20))
    if jump_at is not None:
        o = o.copy()
        o[jump_at:, 0] += 0.15
    return h, o


def _stream(h, o, root, cfg, policy="policy", **over):
    s = refine.StreamingRefiner(
        root / "object" / "object.xml",
        root / policy / "exported" / "policy.pt",
        30.0,
        **_kwargs(cfg, **over),
    )
    frames, emitted_at = [], {}
    for i in range(len(h)):
        for f in s.push(h[i], o[i]):
            emitted_at[f.index] = i
            frames.append(f)
    for f in s.finish():
        emitted_at[f.index] = len(h)
        frames.append(f)
    return refine.stack_frames(frames), emitted_at, s


def test_streaming_equals_offline_with_n_frame_delay(tiny):
    root, cfg = tiny
    h, o = _motion(40, jump_at=20)
    off = refine.refine_sequence(
        h, o, 30.0, root / "object" / "object.xml", root / "policy" / "exported" / "policy.pt", **_kwargs(cfg)
    )
    st, emitted_at, s = _stream(h, o, root, cfg)
    assert off["num_resets"] >= 1  # the jump forced a re-initialisation
    assert set(off) == set(st)
    for k in off:
        np.testing.assert_array_equal(off[k], st[k], err_msg=k)  # bit for bit, NaN included
    N = cfg["env"]["future_frames"]
    assert s.delay_frames == N
    # frame t is out once frame t + N is in (frame 0 with frame N + 1); the last N at finish
    assert emitted_at[0] == N + 1
    for t in range(1, len(h) - N):
        assert emitted_at[t] == max(t + N, N + 1), t
    assert all(emitted_at[t] == len(h) for t in range(len(h) - N, len(h)))
    assert s.num_resets == off["num_resets"]


def test_streaming_equals_offline_for_one_future_frame_without_drift_resets(tiny_n1):
    root, cfg = tiny_n1
    h, o = _motion(25, jump_at=12)
    off = refine.refine_sequence(
        h,
        o,
        30.0,
        root / "object" / "object.xml",
        root / "policy_n1" / "exported" / "policy.pt",
        **_kwargs(cfg, reset_on_deviation=False),
    )
    st, emitted_at, s = _stream(h, o, root, cfg, policy="policy_n1", reset_on_deviation=False)
    for k in off:
        np.testing.assert_array_equal(off[k], st[k], err_msg=k)
    assert s.delay_frames == 1 and emitted_at[0] == 2 and emitted_at[5] == 6


def test_offline_outputs_and_resets(tiny):
    root, cfg = tiny
    h, o = _motion(40, jump_at=20)
    out = refine.refine_sequence(
        h, o, 30.0, root / "object" / "object.xml", root / "policy" / "exported" / "policy.pt", **_kwargs(cfg)
    )
    T = len(h)
    assert out["hand_pose"].shape == (T, 26) and out["object_pose"].shape == (T, 7)
    assert np.isfinite(out["hand_pose"]).all() and np.isfinite(out["object_pose"]).all()
    # frame 0 is the kinematic pose (an initialisation, not a reset)
    np.testing.assert_allclose(out["object_pose"][0], o[0], atol=1e-12)
    np.testing.assert_allclose(out["hand_pose"][0, :6], h[0, :6], atol=1e-9)
    assert not out["resets"][0] and np.isnan(out["reward"][0])
    # the simulated box did not follow the 15 cm jump: re-initialised there from the kinematic pose
    r = int(np.flatnonzero(out["resets"])[0])
    assert 20 <= r <= 21
    np.testing.assert_allclose(out["object_pose"][r], o[r], atol=1e-12)
    assert out["num_resets"] == out["resets"].sum()
    # before the jump the box rests on the table: the contacts could carry all its weight (the
    # contact model explains the motion without the virtual wrench), no residual
    before = slice(3, 19)
    g = 9.81
    np.testing.assert_allclose(out["net_contact_force"][before, 2], BOX_MASS * g, rtol=0.12)
    assert np.linalg.norm(out["residual_force"][before], axis=1).max() < 0.05 * BOX_MASS * g
    # per-contact forces sum to the net contact force; reset frames carry none
    per_frame = np.zeros((T, 3))
    np.add.at(per_frame, out["contact_frame"], out["contact_force"])
    np.testing.assert_allclose(per_frame, out["net_contact_force"], atol=1e-9)
    assert not np.isin(out["contact_frame"], np.flatnonzero(out["resets"] | (np.arange(T) == 0))).any()
    assert (np.diff(out["contact_frame"]) >= 0).all()
    assert (out["contact_hand_body"] == -1).any()  # table contacts
    # the virtual wrench is the action's (bounded by the action scales) plus the base controller's
    assert (np.abs(out["compensation_force"]) <= cfg["env"]["action"]["force"] + BOX_MASS * g).all()


def test_divergence_resets_every_frame(tiny):
    """A simulation that 'diverges' every step (any speed counts) is re-initialised every frame."""
    root, cfg = tiny
    h, o = _motion(12)
    env = {**cfg["env"], "max_qvel": 1e-9}
    out = refine.refine_sequence(
        h,
        o,
        30.0,
        root / "object" / "object.xml",
        root / "policy" / "exported" / "policy.pt",
        **_kwargs(cfg, env=env),
    )
    assert out["resets"][1:].all() and out["num_resets"] == len(h) - 1
    np.testing.assert_allclose(out["object_pose"], o, atol=1e-12)


def test_without_reset_on_deviation_only_divergence_resets(tiny):
    root, cfg = tiny
    h, o = _motion(30, jump_at=15)
    out = refine.refine_sequence(
        h,
        o,
        30.0,
        root / "object" / "object.xml",
        root / "policy" / "exported" / "policy.pt",
        **_kwargs(cfg, reset_on_deviation=False),
    )
    assert out["num_resets"] == 0
    # the box stays where physics keeps it, 15 cm away from the jumped estimate
    assert np.abs(out["object_pose"][20:, 0] - o[20:, 0]).min() > 0.1


def test_refine_file_contract_and_bad_input(tiny, tmp_path):
    root, cfg = tiny
    h, o = _motion(20)
    lost = np.zeros(20, bool)
    lost[5] = True
    kin = tmp_path / "kinematic.npz"
    save_npz(kin, hand_pose=h, object_pose=o, lost=lost, fps=np.float64(30.0), world_from_camera=np.eye(4))
    out = tmp_path / "res" / "refined.npz"
    policy = root / "policy" / "exported" / "policy.pt"
    s = refine.refine_file(
        kin,
        policy,
        root / "object" / "object.xml",
        out,
        table_height=0.0,
        **config_mod.section_defaults("refine"),
    )
    assert s["frames"] == 20 and s["resets"] == 0
    traj = load_trajectory(out, 20)  # what the evaluate and record stages read
    for k in (*refine.WRENCH_KEYS, "contact_frame", "contact_pos", "contact_force", "resets"):
        assert k in traj, k
    assert traj["kinematic_lost"][5] and traj["fps"] == 30.0 and traj["future_frames"] == 5
    # every simulated contact carries its share of the contact model's net force (the demo hand rests on the box)
    assert len(traj["contact_frame"]) > 20
    for t in range(20):
        at = traj["contact_frame"] == t
        np.testing.assert_allclose(
            traj["contact_force"][at].sum(axis=0), traj["net_contact_force"][t], atol=1e-9
        )
    assert not list(out.parent.glob(".*"))  # written atomically, no temporary left

    bad = h.copy()
    bad[3, 7] = np.nan
    save_npz(kin, hand_pose=bad, object_pose=o, fps=np.float64(30.0))
    with pytest.raises(CaptureError, match=r"kinematic\.npz: frame 3: pose is not finite"):
        refine.refine_file(kin, policy, root / "object" / "object.xml", out, table_height=0.0)
    save_npz(kin, hand_pose=h, object_pose=o)
    with pytest.raises(CaptureError, match="missing array 'fps'"):
        refine.refine_file(kin, policy, root / "object" / "object.xml", out, table_height=0.0)
    # a policy trained for N = 5 cannot drive an N = 1 observation
    with pytest.raises(CaptureError, match=r"policy\.pt: the policy does not map"):
        refine.refine_sequence(
            h,
            o,
            30.0,
            root / "object" / "object.xml",
            policy,
            **_kwargs(cfg, env={**cfg["env"], "future_frames": 1}),
        )
    with pytest.raises(CaptureError, match="at least 2"):
        refine.refine_sequence(h[:1], o[:1], 30.0, root / "object" / "object.xml", policy, **_kwargs(cfg))


def test_ablation_variants_merge_validate_and_tables(tmp_path):
    cfg = config_mod.load("config.yaml")
    v = ablation.variant_config(cfg, "n10")
    assert v["env"]["future_frames"] == 10 and v["env"]["action"] == cfg["env"]["action"]
    assert cfg["env"]["future_frames"] == 5  # the configuration itself is untouched
    assert ablation.is_main(cfg, "scm") and ablation.is_main(cfg, "n5") and not ablation.is_main(cfg, "pcm")
    # a training seed is all that differs: a policy of its own (training spread), the captures unchanged
    assert not ablation.is_main(cfg, "seed_1")
    assert ablation.variant_config(cfg, "seed_1")["seed"] == cfg["seed"]
    same = {"s": {"label": "s", "overrides": {"train": {"seed": cfg["seed"]}}}}
    same_seed = {**cfg, "ablation": {"variants": same}}
    assert ablation.is_main(same_seed, "s")  # null means the top-level seed: the same run
    bad = {**cfg, "ablation": {"variants": {"x": {"label": "x", "overrides": {"env": {"future_frame": 2}}}}}}
    with pytest.raises(config_mod.ConfigError, match=r"ablation\.variants\.x\.overrides: .*future_frame"):
        ablation.variant_config(bad, "x")

    rows = []
    for var, label, phys in (("no_cm", "w/o CM", 70.0), ("scm", "SCM", 90.0)):
        ev = {"method": var, "capture": "test_000", "phys_pct": phys}
        ev.update({k: 1.0 for k in ablation.METRIC_COLUMNS[2:] if k not in ev})
        refined = tmp_path / f"{var}.npz"
        np.savez(refined, reward=np.array([np.nan, 0.5, 0.7]), num_resets=np.int64(2))
        summ = tmp_path / f"{var}.json"
        summ.write_text('{"last": {"reward/reward": 0.8}}')
        rows.append(ablation.ablation_row(var, label, ev, refined, summ))
    out = [tmp_path / f"ablation.{e}" for e in ("csv", "md", "png")]
    ablation.write_ablation("box", rows, {"SCM": [(0, 0.1), (1, 0.2)]}, *out)
    back = ablation.read_ablation_csv(out[0])
    assert [r["label"] for r in back] == ["w/o CM", "SCM"]
    assert back[0]["phys_pct"] == 70.0 and back[0]["refine_reward"] == pytest.approx(0.6)
    assert back[1]["resets"] == 2.0 and back[1]["train_reward"] == 0.8
    assert "(91.06)" in out[1].read_text()  # the paper's SCM Phys. for the box, for reference
    assert out[2].read_bytes()[:4] == b"\x89PNG"


def test_refine_file_simulates_with_the_policys_own_configuration(tiny_n1, tmp_path):
    """The policy bundle: refine_file takes env / rewards / contact_model from the policy's folder
    (what it was trained with), so the N = 1 policy refines with N = 1 although nobody says so, and
    a policy without its configuration is one error naming the missing file."""
    root, _ = tiny_n1  # beside the N = 5 policy of ``tiny``
    h, o = _motion(12)
    kin = tmp_path / "kinematic.npz"
    save_npz(kin, hand_pose=h, object_pose=o, fps=np.float64(30.0))
    xml = root / "object" / "object.xml"
    for folder, n in (("policy", 5), ("policy_n1", 1)):
        out = tmp_path / folder / "refined.npz"
        refine.refine_file(kin, root / folder / "exported" / "policy.pt", xml, out, table_height=0.0)
        assert int(np.load(out)["future_frames"]) == n
    lone = tmp_path / "lone" / "exported" / "policy.pt"
    lone.parent.mkdir(parents=True)
    lone.write_bytes((root / "policy" / "exported" / "policy.pt").read_bytes())
    with pytest.raises(CaptureError, match=r"lone/config\.yaml: missing"):
        refine.refine_file(kin, lone, xml, tmp_path / "x.npz", table_height=0.0)


def test_refinement_controller_frequency_holds_the_object_closer(tiny, tmp_path):
    """refine.object_controller_hz / _updates: a stiffer base object controller, recomputed five
    times a policy step, in refinement than in training keeps the simulated object closer to a reference that moves it (in the air, out of the hand's
    reach: the controller alone carries it)."""
    root, _ = tiny
    h, o = _motion(30)
    o = o.copy()
    o[:, 2] += 0.15
    o[:, 0] += 0.03 * np.sin(np.linspace(0.0, 2.0 * np.pi, len(o)))
    kin = tmp_path / "kinematic.npz"
    save_npz(kin, hand_pose=h, object_pose=o, fps=np.float64(30.0))
    err = {}
    for hz, updates in ((None, None), (16.0, 5)):
        out = tmp_path / f"refined_{hz}.npz"
        refine.refine_file(kin, root / "policy" / "exported" / "policy.pt", root / "object" / "object.xml",
                           out, table_height=0.0, object_controller_hz=hz,
                           object_controller_updates=updates)  # fmt: skip
        err[hz] = np.linalg.norm(np.load(out)["object_pose"][:, :3] - o[:, :3], axis=1).mean()
    assert err[16.0] < 0.5 * err[None], err
