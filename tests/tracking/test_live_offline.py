"""``hoic live`` and ``hoic track`` share one per-frame estimator (``track.FrameTracker``): the live
tracker's per-frame poses equal the offline kinematic output (track_capture, then write_kinematic
into the canonical frame) for the same frames, bit for bit."""

from __future__ import annotations

import json

import numpy as np
from clips import write_clip

from hoic import config, geometry
from hoic.capture import Capture, load_object_yaml, write_png
from hoic.object.canonical import write_kinematic
from hoic.refine.live import LiveTracker
from hoic.tracking.track import load_track, track_capture

CFG = config.load("config.yaml")


def _kinematic(track_npz, canonical_from_local: np.ndarray, tmp_path) -> dict:
    """The offline kinematic.npz of clip_000 for a given canonical frame."""
    obj = tmp_path / "object"
    obj.mkdir()
    (obj / "frames.json").write_text(
        json.dumps({"canonical_from_local": {"clip_000": canonical_from_local.tolist()}})
    )
    write_kinematic(track_npz, obj, "clip_000", tmp_path / "kinematic.npz")
    return load_track(tmp_path / "kinematic.npz")


def _live(cap_dir, canonical_from_local: np.ndarray) -> tuple[list, list, np.ndarray]:
    """Every frame through the live tracker, decoded and downsampled as run_live's player does."""
    cap = Capture.open(cap_dir)
    tracker = LiveTracker(
        cap, load_object_yaml(cap.path.parent), canonical_from_local, seed=CFG["seed"], **CFG["tracking"]
    )
    hand, obj, lost = [], [], []
    for i in range(len(cap)):
        hp, op, ls = tracker.step(tracker.downsample(cap.color(i)), tracker.downsample(cap.depth(i)))
        hand.append(hp)
        obj.append(op)
        lost.append(ls)
    return hand, obj, np.array(lost)


def _assert_same(hand: list, obj: list, lost: np.ndarray, kin: dict) -> None:
    T = len(kin["hand_pose"])
    assert len(hand) == len(obj) == T
    np.testing.assert_array_equal(lost, kin["lost"])
    # before a first fit live has no pose (those frames are not refined), offline holds the first one
    for live, off in ((hand, kin["hand_pose"]), (obj, kin["object_pose"])):
        found = [i for i, p in enumerate(live) if p is not None]
        assert found and found == list(range(found[0], T))
        np.testing.assert_array_equal(np.array([live[i] for i in found]), off[found])


def test_live_equals_offline_in_the_canonical_frame(tracked_clip, tmp_path):
    """The session clip (tracked with the default config and seed, as here), in a canonical frame
    turned and shifted against the capture's own object frame."""
    C = geometry.pose_to_mat(np.r_[0.01, -0.02, 0.03, geometry.rotvec_to_quat(np.array([0.3, -0.2, 1.1]))])
    kin = _kinematic(tracked_clip["track"], C, tmp_path)
    hand, obj, lost = _live(tracked_clip["capture"], C)
    assert all(p is not None for p in hand) and all(p is not None for p in obj)
    _assert_same(hand, obj, lost, kin)


def test_live_equals_offline_with_dropouts_and_an_estimated_world(tmp_path):
    """No depth in the first frame (nothing found yet) and in two later ones (poses held, flagged
    lost), and no world_from_camera (the table plane defines the world for both)."""
    cap = write_clip(tmp_path / "raw", n=12)
    for i in (0, 6, 7):
        write_png(cap / "depth" / f"{i:06d}.png", np.zeros((480, 640), np.uint16))
    d = json.loads((cap / "intrinsics.json").read_text())
    del d["world_from_camera"]
    (cap / "intrinsics.json").write_text(json.dumps(d))
    track_capture(
        cap,
        load_object_yaml(cap.parent),
        tmp_path / "t.npz",
        tmp_path / "f.npz",
        seed=CFG["seed"],
        **CFG["tracking"],
    )
    assert bool(load_track(tmp_path / "t.npz")["world_estimated"])
    kin = _kinematic(tmp_path / "t.npz", np.eye(4), tmp_path)
    assert kin["lost"][[0, 6, 7]].all() and not kin["lost"][[1, 5, 8, 11]].any()
    hand, obj, lost = _live(cap, None)
    assert hand[0] is None and obj[0] is None and hand[1] is not None and obj[1] is not None
    _assert_same(hand, obj, lost, kin)
