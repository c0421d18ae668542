"""Sensor model (hoic/synth/sensor.py) on synthetic arrays."""

from __future__ import annotations

import numpy as np
import pytest

from hoic.synth import sensor

QUIET = dict(lateral_px=0.0, edge_dropout=0.0, mean_holes=0.0, pixel_dropout=0.0, dark_dropout=0.0)


def test_axial_sigma_is_the_published_model():
    # Nguyen et al. 2012: 1.2 mm + 1.9 mm (z - 0.4)^2
    assert sensor.axial_sigma(0.4) == pytest.approx(0.0012)
    assert sensor.axial_sigma(1.0) == pytest.approx(0.0012 + 0.0019 * 0.36)
    assert sensor.axial_sigma(1.4) > sensor.axial_sigma(0.7) > sensor.axial_sigma(0.4)


@pytest.mark.parametrize("z", [0.5, 1.2])
def test_axial_noise_matches_sigma_and_is_quantised(z):
    rng = np.random.default_rng(0)
    plane = np.full((240, 320), z, np.float32)
    d = sensor.depth_image(plane, rng, depth_scale=1000.0, **QUIET)
    assert d.dtype == np.uint16
    m = d.astype(float) / 1000.0  # whole millimetres
    assert abs(m.mean() - z) < 2e-4
    # quantisation adds 1/12 mm^2 of variance
    assert np.sqrt(m.var() - 1e-6 / 12) == pytest.approx(float(sensor.axial_sigma(z)), rel=0.05)


def test_same_generator_state_same_image_and_seeds_differ():
    z = np.full((60, 80), 0.6, np.float32)
    a = sensor.depth_image(z, np.random.default_rng(3))
    b = sensor.depth_image(z, np.random.default_rng(3))
    c = sensor.depth_image(z, np.random.default_rng(4))
    assert np.array_equal(a, b) and not np.array_equal(a, c)


def test_edges_lose_depth_flat_parts_keep_it():
    z = np.full((100, 100), 0.9, np.float32)
    z[:, 50:] = 0.5  # an occluding edge at column 50
    kw = dict(QUIET, edge_dropout=1.0)
    d = sensor.depth_image(z, np.random.default_rng(0), **kw)
    assert (d[:, 49:51] == 0).all()  # both sides of the discontinuity
    assert (d[:, :45] > 0).all() and (d[:, 55:] > 0).all()


def test_range_limits_dark_surfaces_and_holes():
    z = np.full((80, 80), 0.6, np.float32)
    z[:10] = 2.0  # beyond max_range
    z[10:20] = 0.0  # nothing rendered
    dark = np.zeros_like(z, bool)
    dark[40:50, 40:50] = True
    d = sensor.depth_image(z, np.random.default_rng(0), dark, **dict(QUIET, dark_dropout=1.0))
    assert (d[:20] == 0).all() and (d[40:50, 40:50] == 0).all()
    assert (d[25:38] > 0).all()
    holes = sensor.hole_mask((200, 200), np.random.default_rng(1), 5.0, (3.0, 6.0), 0.0)
    assert 0 < holes.mean() < 0.05


def test_lateral_jitter_moves_edges_by_about_a_pixel():
    z = np.zeros((200, 200), np.float32)
    z[:, 100:] = 1.0
    j = sensor.lateral_jitter(z, np.random.default_rng(0), 0.8)
    changed = np.flatnonzero((j != z).any(axis=0))
    assert changed.min() >= 96 and changed.max() <= 103  # only columns next to the edge
    flat = np.full((50, 50), 0.7, np.float32)
    assert np.array_equal(sensor.lateral_jitter(flat, np.random.default_rng(0), 0.8), flat)


def test_color_noise_level():
    img = np.full((200, 200, 3), 100, np.uint8)
    out = sensor.color_image(
        img, np.random.default_rng(0), exposure_jitter=0.0, blur_sigma=0.0, shot_noise=0.6, read_noise=1.5
    )
    assert out.dtype == np.uint8
    assert out.astype(float).mean() == pytest.approx(100, abs=0.2)
    assert out.astype(float).std() == pytest.approx(np.sqrt(0.6 * 100 + 1.5**2), rel=0.05)
