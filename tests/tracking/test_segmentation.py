"""Segmentation of rendered frames against their ground-truth masks; the table plane and world frame."""

from __future__ import annotations

import numpy as np
import pytest
from clips import BOX_RGB, HAND_RGB, camera, clip_motion

from hoic import geometry
from hoic.synth.objects import make_mesh
from hoic.testing.render import SceneRenderer, add_sensor_noise
from hoic.tracking.segmentation import (
    Segmenter,
    backproject,
    estimate_table_plane,
    table_plane_from_world,
    world_from_table,
)


def iou(a, b):
    return (a & b).sum() / max((a | b).sum(), 1)


@pytest.fixture(scope="module")
def frames():
    intr = camera()
    r = SceneRenderer(
        intr, make_mesh("box", (39, 61, 106)), object_rgb=BOX_RGB, hand_rgb=HAND_RGB, skin_scale=1.1
    )
    hands, objs = clip_motion(intr, 20)
    out = [r.render(hands[i], objs[i]) for i in (0, 19)]
    r.close()
    return intr, out


def test_masks_agree_with_ground_truth(frames):
    intr, out = frames
    K = intr.K.copy()
    K[:2] /= 2
    seg = Segmenter(BOX_RGB, HAND_RGB, (0.2, 1.2), table_plane_from_world(intr.world_from_camera), K)
    rng = np.random.default_rng(0)
    for f in out:
        d = add_sensor_noise(f.depth, rng)[::2, ::2]
        s = seg(f.color[::2, ::2], d)
        gt_obj, gt_hand = f.object[::2, ::2], f.hand[::2, ::2]
        # the bottom table_margin_m of the box is table by construction: compare above it
        assert iou(s.object, gt_obj) > 0.8
        assert iou(s.hand, gt_hand) > 0.8
        assert not (s.object & s.hand).any()


def test_without_color_hint_match_nothing_is_object(frames):
    intr, out = frames
    K = intr.K.copy()
    K[:2] /= 2
    seg = Segmenter((20, 200, 40), HAND_RGB, (0.2, 1.2), table_plane_from_world(intr.world_from_camera), K)
    s = seg(out[0].color[::2, ::2], out[0].depth[::2, ::2])
    assert s.object.sum() == 0 and s.hand.sum() > 500


def test_table_plane_estimate_and_world_frame(frames):
    intr, out = frames
    d = add_sensor_noise(out[0].depth, np.random.default_rng(1))
    plane = estimate_table_plane(d, intr.K, (0.2, 1.2))
    true = table_plane_from_world(intr.world_from_camera)
    assert np.degrees(np.arccos(np.clip(plane[:3] @ true[:3], -1, 1))) < 1.0
    assert plane[3] == pytest.approx(true[3], abs=0.003)
    W = world_from_table(plane)
    table_px = ~out[0].hand & ~out[0].object & (out[0].depth > 0)
    pts = geometry.transform_points(W, backproject(d, intr.K)[table_px & (d > 0)])
    assert np.median(np.abs(pts[:, 2])) < 0.002  # the table is z = 0
    assert W[2, 3] > 0.2  # the camera is above it


def test_object_base_below_the_table_margin_joins_the_shape_not_the_fit(frames):
    """The table margin takes the box's lowest millimetres for table; ``object_floor_m`` gives the
    object-coloured ones that touch its mask back to ``object_shape`` (the fusion's mask), and
    leaves ``object`` (ICP's points) and the table as they were."""
    intr, out = frames
    K = intr.K.copy()
    K[:2] /= 2
    plane = table_plane_from_world(intr.world_from_camera)
    rng = np.random.default_rng(0)
    for f in out:
        d = add_sensor_noise(f.depth, rng)[::2, ::2]
        c, gt = f.color[::2, ::2], f.object[::2, ::2]
        off = Segmenter(BOX_RGB, HAND_RGB, (0.2, 1.2), plane, K)(c, d)
        on = Segmenter(BOX_RGB, HAND_RGB, (0.2, 1.2), plane, K, object_floor_m=0.002)(c, d)
        np.testing.assert_array_equal(on.object, off.object)
        np.testing.assert_array_equal(off.object_shape, off.object)
        added = on.object_shape & ~on.object
        assert added.sum() > 0.02 * gt.sum()  # the base band is there, and it is the box's
        assert (added & gt).sum() >= 0.9 * added.sum()
        assert iou(on.object_shape, gt) > iou(on.object, gt) + 0.01
        pts = backproject(d, K)[added]
        height = pts @ plane[:3] + plane[3]
        assert np.all((height > 0.002) & (height <= 0.008 + 1e-6))
