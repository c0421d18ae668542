"""Bad files between the stages (issue 15): one error naming the file and the field, non-zero exit,
no output left behind.

* case 5: sequence files with an fps field (kinematic.npz, heuristic.npz, refined.npz,
  dataset.npz; labels.npz) read by refinement, the heuristic, packaging, evaluation, training;
* case 8: an rsl-rl checkpoint that torch.load(weights_only=True) refuses (resuming training);
* case 9: ``hoic synth`` killed with SIGKILL leaves nothing in the system's temporary folder, and
  the next run removes what it left beside the output.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml
from builders import run_hoic, write_eval_capture

from hoic import config as config_mod
from hoic.capture import CaptureError, Intrinsics, save_npz, write_json
from hoic.learn import dataset
from hoic.testing.demo import demo_motion, demo_reference

REPO = Path(__file__).resolve().parents[2]
T = 20


def _one_error(r: subprocess.CompletedProcess) -> str:
    assert r.returncode != 0, r.stdout + r.stderr
    assert "Traceback" not in r.stderr, r.stderr
    errors = [line for line in r.stderr.splitlines() if line.startswith("error:")]
    assert len(errors) == 1, r.stderr
    return errors[0]


def _no_output(out: Path) -> None:
    assert not out.exists(), out
    if out.parent.is_dir():  # nor a temporary file of an atomic write
        assert not [p for p in out.parent.iterdir() if p.name.startswith(".")], list(out.parent.iterdir())


# ---------------------------------------------------------------- case 5: sequence files


def _sequence(**over) -> dict:
    """kinematic.npz arrays of a T-frame demo motion (as hoic.object.canonical writes them)."""
    h, o = demo_motion(frames=T)
    arrays = {
        "hand_pose": h,
        "object_pose": o,
        "lost": np.zeros(T, bool),
        "timestamps": np.arange(T) / 30.0,
        "fps": np.float64(30.0),
        "world_from_camera": np.eye(4),
    }
    arrays.update(over)
    return {k: v for k, v in arrays.items() if v is not None}


def _with(key, fn):
    def make():
        a = _sequence()
        a[key] = fn(a[key].copy())
        return a

    return make


def _set(a, index, value):
    a[index] = value
    return a


# (id, arrays, message fragment after "<file>: ", rejected where non-finite frames are allowed too)
KINEMATIC = [
    (
        "fps_zero",
        lambda: _sequence(fps=np.float64(0.0)),
        "'fps' must be a finite frame rate > 0, got 0",
        True,
    ),
    (
        "fps_nan",
        lambda: _sequence(fps=np.float64(np.nan)),
        "'fps' must be a finite frame rate > 0, got nan",
        True,
    ),
    (
        "fps_negative",
        lambda: _sequence(fps=np.float64(-30.0)),
        "'fps' must be a finite frame rate > 0, got -30",
        True,
    ),
    (
        "fps_inf",
        lambda: _sequence(fps=np.float64(np.inf)),
        "'fps' must be a finite frame rate > 0, got inf",
        True,
    ),
    ("fps_missing", lambda: _sequence(fps=None), "missing array 'fps'", True),
    ("fps_text", lambda: _sequence(fps=np.array("thirty")), "'fps' must be one frame rate (a number)", True),
    ("fps_two_values", lambda: _sequence(fps=np.array([30.0, 30.0])), "'fps' must be one frame rate", True),
    ("hand_pose_missing", lambda: _sequence(hand_pose=None), "missing array 'hand_pose'", True),
    (
        "hand_pose_width",
        _with("hand_pose", lambda a: a[:, :20]),
        f"'hand_pose' has shape ({T}, 20), expected ({T}, 26)",
        True,
    ),
    (
        "object_pose_frames",
        _with("object_pose", lambda a: a[:-1]),
        f"'object_pose' has shape ({T - 1}, 7), expected {T} frames of 'hand_pose'",
        True,
    ),
    (
        "lost_frames",
        _with("lost", lambda a: a[:-2]),
        f"'lost' has shape ({T - 2},), expected {T} frames",
        True,
    ),
    (
        "no_frames",
        lambda: _sequence(
            hand_pose=np.zeros((0, 26)),
            object_pose=np.zeros((0, 7)),
            lost=np.zeros(0, bool),
            timestamps=np.zeros(0),
        ),
        "'hand_pose' has 0 frame(s), at least",
        True,
    ),
    ("text_poses", _with("hand_pose", lambda a: a.astype(str)), "'hand_pose' must be numeric", True),
    (
        "zero_quaternion",
        _with("object_pose", lambda a: _set(a, (4, slice(3, 7)), 0.0)),
        "frame 4: 'object_pose' quaternion is zero",
        True,
    ),
    (
        "world_from_camera_3x3",
        lambda: _sequence(world_from_camera=np.eye(3)),
        "'world_from_camera' must be a finite 4x4 matrix",
        True,
    ),
    (
        "hand_pose_nan",
        _with("hand_pose", lambda a: _set(a, (3, 7), np.nan)),
        "frame 3: pose is not finite ('hand_pose', 1 frames)",
        False,
    ),
    (
        "object_pose_inf",
        _with("object_pose", lambda a: _set(a, (5, 0), np.inf)),
        "frame 5: pose is not finite ('object_pose', 1 frames)",
        False,
    ),
]
IDS = [c[0] for c in KINEMATIC]
FINITE_ONLY = [c for c in KINEMATIC if c[3]]


def _write(path: Path, make) -> Path:
    save_npz(path, **make())
    return path


def _refine(kinematic: Path, out: Path, tmp_path: Path) -> None:
    from hoic.refine.offline import refine_file

    cfg = config_mod.load(REPO / "config.yaml")
    refine_file(
        kinematic,
        tmp_path / "policy.pt",  # never read: the kinematic file is checked first
        tmp_path / "object" / "object.xml",
        out,
        table_height=0.0,
        **cfg["refine"],
    )


@pytest.mark.parametrize("fps", ["0", "nan", "-30"])
def test_hoic_refine_with_a_bad_fps_is_one_error(tmp_path, fps):
    """The issue's case: ``hoic refine`` on a kinematic.npz with fps 0, NaN or -30."""
    kin = tmp_path / "work" / "box" / "cap" / "kinematic.npz"
    save_npz(kin, **_sequence(fps=np.float64(float(fps))))
    out = tmp_path / "results" / "box" / "cap" / "refined.npz"
    r = run_hoic(
        "--config",
        str(REPO / "config.yaml"),
        "refine",
        str(kin),
        str(out),
        "--policy",
        str(tmp_path / "policy" / "exported" / "policy.pt"),
        "--object",
        str(tmp_path / "object"),
        cwd=tmp_path,
    )
    got = {"0": "0", "nan": "nan", "-30": "-30"}[fps]
    assert _one_error(r) == f"error: {kin}: 'fps' must be a finite frame rate > 0, got {got}"
    _no_output(out)


@pytest.mark.parametrize(("make", "what"), [c[1:3] for c in KINEMATIC], ids=IDS)
def test_refine_stage_names_the_file_and_field(tmp_path, make, what):
    kin = _write(tmp_path / "kinematic.npz", make)
    out = tmp_path / "results" / "refined.npz"
    with pytest.raises(CaptureError) as e:
        _refine(kin, out, tmp_path)
    assert str(e.value).startswith(f"{kin}: {what}"), str(e.value)
    assert len(e.value.problems) == 1
    _no_output(out)


@pytest.mark.parametrize(("make", "what"), [c[1:3] for c in KINEMATIC], ids=IDS)
def test_heuristic_stage_names_the_file_and_field(tmp_path, make, what):
    from hoic.refine.heuristic import heuristic_file

    kin = _write(tmp_path / "kinematic.npz", make)
    out = tmp_path / "work" / "heuristic.npz"
    with pytest.raises(CaptureError, match="^" + re.escape(f"{kin}: {what}")):
        heuristic_file(kin, tmp_path / "object", out, table_height=0.0)
    _no_output(out)


@pytest.mark.parametrize(("make", "what"), [c[1:3] for c in FINITE_ONLY], ids=[c[0] for c in FINITE_ONLY])
def test_package_stage_names_the_file_and_field(tmp_path, make, what):
    """Packaging allows non-finite frames (clips split there); everything else is an error."""
    kin = _write(tmp_path / "cap" / "kinematic.npz", make)
    out = tmp_path / "work" / "dataset.npz"
    with pytest.raises(CaptureError, match="^" + re.escape(f"{kin}: {what}")):
        dataset.package({"cap": kin}, {}, "object.xml", out, source="kinematic", min_clip_frames=2)
    _no_output(out)


def _eval_capture(tmp_path: Path) -> Path:
    return write_eval_capture(tmp_path / "raw" / "box" / "cap", T)


def _evaluate(trajectory: Path, kinematic: Path, tmp_path: Path, out: Path) -> None:
    from hoic.eval.evaluate import evaluate_file

    evaluate_file(trajectory, kinematic, _eval_capture(tmp_path), tmp_path / "object", out, method="hoic")


def _heuristic_arrays(**over) -> dict:
    a = _sequence()
    a["reference_hand_pose"] = a["hand_pose"].copy()
    a.update(over)
    return a


def _labels(tmp_path: Path, **over) -> Path:
    cap = tmp_path / "raw" / "box" / "cap"
    write_json(
        cap / "intrinsics.json", Intrinsics(64, 48, 60.0, 60.0, 31.5, 23.5, 1000.0, 30.0, np.eye(4)).to_json()
    )
    h, o = demo_motion(frames=T)
    save_npz(cap / "labels" / "labels.npz", **{"hand_pose": h, "object_pose": o, **over})
    return cap / "labels" / "labels.npz"


def _case_heuristic_refine(tmp_path):
    f = tmp_path / "work" / "heuristic.npz"
    save_npz(f, **_heuristic_arrays(fps=np.float64(np.nan)))
    out = tmp_path / "results" / "refined.npz"
    return f, out, lambda: _refine(f, out, tmp_path), "'fps' must be a finite frame rate > 0, got nan"


def _case_heuristic_package(tmp_path):
    f = tmp_path / "work" / "heuristic.npz"
    save_npz(f, **_heuristic_arrays(fps=np.float64(0.0)))
    out = tmp_path / "work" / "dataset.npz"
    run = lambda: dataset.package({"cap": f}, {}, "object.xml", out, source="heuristic")  # noqa: E731
    return f, out, run, "'fps' must be a finite frame rate > 0, got 0"


def _case_heuristic_reference_frames(tmp_path):
    f = tmp_path / "work" / "heuristic.npz"
    save_npz(f, **_heuristic_arrays(reference_hand_pose=np.zeros((T + 3, 26))))
    out = tmp_path / "work" / "dataset.npz"
    run = lambda: dataset.package({"cap": f}, {}, "object.xml", out, source="heuristic")  # noqa: E731
    return f, out, run, f"'hand_pose' has shape ({T}, 26), expected {T + 3} frames of 'reference_hand_pose'"


def _case_refined_evaluate(tmp_path):
    kin = tmp_path / "work" / "kinematic.npz"
    save_npz(kin, **_sequence())
    f = tmp_path / "results" / "refined.npz"
    save_npz(f, **_sequence(fps=np.float64(-30.0)))
    out = tmp_path / "results" / "eval_hoic.npz"
    return f, out, lambda: _evaluate(f, kin, tmp_path, out), "'fps' must be a finite frame rate > 0, got -30"


def _case_kinematic_evaluate(tmp_path):
    kin = tmp_path / "work" / "kinematic.npz"
    save_npz(kin, **_sequence(fps=np.float64(0.0)))
    traj = tmp_path / "results" / "refined.npz"
    save_npz(traj, **_sequence())
    out = tmp_path / "results" / "eval_hoic.npz"
    return (
        kin,
        out,
        lambda: _evaluate(traj, kin, tmp_path, out),
        "'fps' must be a finite frame rate > 0, got 0",
    )


def _case_labels_frames(tmp_path):
    h, _ = demo_motion(frames=T)
    f = _labels(tmp_path, hand_pose=h[:-1])
    out = tmp_path / "work" / "dataset.npz"
    run = lambda: dataset.package({"cap": f}, {}, "object.xml", out, source="ground_truth")  # noqa: E731
    return f, out, run, f"'object_pose' has shape ({T}, 7), expected {T - 1} frames of 'hand_pose'"


def _case_dataset_train(tmp_path):
    from hoic.learn.train import train

    ref = demo_reference(tmp_path / "object", frames=T, clips=2)
    ref.fps = 0.0
    f = tmp_path / "work" / "dataset.npz"
    dataset.save(ref, f)
    out = tmp_path / "work" / "policy"
    run = lambda: train(f, out, config=config_mod.load(REPO / "config.yaml"), threads=1)  # noqa: E731
    return f, out, run, "'fps' must be a finite frame rate > 0, got 0"


OTHER_FILES = {
    "heuristic_npz_fps_nan_refine": _case_heuristic_refine,
    "heuristic_npz_fps_zero_package": _case_heuristic_package,
    "heuristic_npz_reference_frames_package": _case_heuristic_reference_frames,
    "refined_npz_fps_negative_evaluate": _case_refined_evaluate,
    "kinematic_npz_fps_zero_evaluate": _case_kinematic_evaluate,
    "labels_npz_frames_package": _case_labels_frames,
    "dataset_npz_fps_zero_train": _case_dataset_train,
}


@pytest.mark.parametrize("case", list(OTHER_FILES), ids=list(OTHER_FILES))
def test_other_sequence_files_use_the_same_check(tmp_path, case):
    path, out, run, what = OTHER_FILES[case](tmp_path)
    with pytest.raises(CaptureError) as e:
        run()
    assert str(e.value) == f"{path}: {what}"
    _no_output(out)


# ---------------------------------------------------------------- case 8: checkpoints


class _Payload:
    """Unpickling this creates ``marker`` (what a crafted checkpoint could do instead)."""

    def __init__(self, marker: Path):
        self.marker = str(marker)

    def __reduce__(self):
        return (open, (self.marker, "w"))


def _train_setup(tmp_path: Path) -> tuple[Path, Path, Path, dict]:
    """dataset.npz, a tiny-profile config file, the policy folder with run.json of this run (so
    that the checkpoint in it is resumed, not discarded as another run's)."""
    from hoic.learn.train import run_fingerprint

    ref = demo_reference(tmp_path / "object", frames=T, clips=2)
    ds = tmp_path / "dataset.npz"
    dataset.save(ref, ds)
    cfg_file = tmp_path / "config.yaml"
    cfg_file.write_text(
        yaml.safe_dump(
            {
                "env": {"num_threads": 1},
                "train": {
                    "profile": "tiny",
                    "profiles": {"tiny": {"num_envs": 4, "num_steps_per_env": 8, "samples": 64}},
                    "save_interval": 1,
                    "network": {"actor_hidden_dims": [32], "critic_hidden_dims": [32]},
                },
            }
        )
    )
    cfg = config_mod.load(cfg_file)
    out = tmp_path / "policy"
    write_json(out / "run.json", {"fingerprint": run_fingerprint(ds, cfg, "tiny", cfg["seed"])})
    return ds, cfg_file, out, cfg


def _checkpoint(kind: str, marker: Path) -> tuple[dict, dict]:
    state = {"actor_state_dict": {}, "critic_state_dict": {}, "optimizer_state_dict": {}, "iter": 5}
    if kind == "code_payload":
        return {**state, "infos": _Payload(marker)}, {}
    if kind == "payload_legacy_format":
        return {**state, "infos": _Payload(marker)}, {"_use_new_zipfile_serialization": False}
    if kind == "custom_class":
        return {**state, "infos": Path("/x")}, {}
    raise AssertionError(kind)


def _assert_not_resumed(out: Path, marker: Path) -> None:
    assert not marker.exists(), "the checkpoint's code ran"
    for f in ("exported/policy.pt", "curve.png", "summary.json"):
        assert not (out / f).exists(), f
    assert not list(out.glob("events.out.tfevents.*"))


@pytest.mark.parametrize("kind", ["code_payload", "payload_legacy_format", "custom_class"])
def test_resume_refuses_a_checkpoint_weights_only_cannot_load(tmp_path, kind):
    from hoic.learn.train import train

    ds, _, out, cfg = _train_setup(tmp_path)
    marker = tmp_path / "code_ran"
    ck, kw = _checkpoint(kind, marker)
    torch.save(ck, out / "model_5.pt", **kw)
    with pytest.raises(CaptureError) as e:
        train(ds, out, config=cfg, threads=1)
    msg = str(e.value)
    assert msg.startswith(
        f"{out / 'model_5.pt'}: not a plain rsl-rl checkpoint: torch.load(weights_only=True) refuses it"
    ), msg
    _assert_not_resumed(out, marker)
    assert (out / "model_5.pt").is_file()  # left for the user to look at, never deleted silently


def test_hoic_train_refuses_a_code_payload_checkpoint(tmp_path):
    ds, cfg_file, out, _ = _train_setup(tmp_path)
    marker = tmp_path / "code_ran"
    torch.save(_checkpoint("code_payload", marker)[0], out / "model_5.pt")
    r = run_hoic("--config", str(cfg_file), "train", str(ds), str(out), cwd=tmp_path)
    err = _one_error(r)
    assert err.startswith(f"error: {out / 'model_5.pt'}: not a plain rsl-rl checkpoint"), err
    assert "(it references ['io.open'])" in err, err
    _assert_not_resumed(out, marker)


# ---------------------------------------------------------------- case 9: killed synth


def _demo_box(raw: Path) -> Path:
    from hoic.synth.objects import make_mesh

    obj = raw / "box"
    obj.mkdir(parents=True)
    make_mesh("box", (39, 61, 106)).export(obj / "mesh.obj")
    (obj / "object.yaml").write_text(
        yaml.safe_dump(
            {
                "name": "box",
                "mass": 0.021,
                "mesh": "mesh.obj",
                "test_captures": [],
                "color_hints": {"object_rgb": [200, 60, 45], "hand_rgb": [205, 155, 125]},
            }
        )
    )
    return obj


def _leftovers(obj: Path) -> list[Path]:
    """The capture's hidden temporary folders beside it (raw/box/.clip.XXXXXXXX)."""
    return sorted(p for p in obj.iterdir() if p.is_dir() and p.name.startswith(".clip."))


def test_killed_synth_leaves_nothing_in_the_system_temp_and_the_next_run_cleans_up(tmp_path, monkeypatch):
    from hoic.synth.generate import generate_capture

    obj = _demo_box(tmp_path / "raw")
    cfg = yaml.safe_load((REPO / "config.yaml").read_text())
    cfg["synth"]["camera"].update(
        width=160, height=120, fx=153.3, fy=153.3, cx=78.5, cy=58.6
    )  # small renders
    cfg_file = tmp_path / "config.yaml"
    cfg_file.write_text(yaml.safe_dump(cfg))
    system_tmp = tmp_path / "system_tmp"
    system_tmp.mkdir()

    env = {**os.environ, "PYTHONPATH": str(REPO), "TMPDIR": str(system_tmp)}
    cmd = [
        sys.executable,
        "-m",
        "hoic.cli",
        "--config",
        str(cfg_file),
        "synth",
        "box",
        "clip",
        "--seconds",
        "2",
        "--raw",
        str(tmp_path / "raw"),
    ]
    p = subprocess.Popen(cmd, cwd=tmp_path, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 120
        while not (_leftovers(obj) or any(system_tmp.iterdir())):  # its temporary folder exists
            assert p.poll() is None, p.stderr.read().decode()
            assert time.monotonic() < deadline, "hoic synth made no temporary folder"
            time.sleep(0.02)
        time.sleep(0.5)  # well inside the run (object model, simulation)
        assert p.poll() is None, "hoic synth finished before it was killed"
    finally:
        p.send_signal(signal.SIGKILL)
        p.wait()
        p.stderr.close()
    assert sorted(os.listdir(system_tmp)) == []  # nothing in the system's temporary folder
    left = _leftovers(obj)
    assert len(left) == 1 and left[0].parent == obj  # beside the output, as .clip.XXXXXXXX
    assert not (obj / "clip").exists()  # no partial capture

    # another capture's temporary folder is not this capture's leftover
    other = obj / ".clip_b.abcd1234"
    other.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(system_tmp))
    cfg_synth = config_mod.load(cfg_file)["synth"]
    generate_capture(obj, "clip", 0.2, 0, **cfg_synth)
    assert _leftovers(obj) == []  # the killed run's folder is gone
    assert (obj / "clip" / "intrinsics.json").is_file()
    assert other.is_dir()
    assert sorted(os.listdir(system_tmp)) == []
    assert sorted(p.name for p in obj.iterdir()) == [".clip_b.abcd1234", "clip", "mesh.obj", "object.yaml"]
