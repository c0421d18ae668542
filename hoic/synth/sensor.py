"""Sensor model of a short-range RGBD camera (SR300 / Kinect class), pure array functions.

Depth (``depth_image``), applied to the renderer's ideal z-depth in this order:
  1. lateral noise: every pixel reads its depth from a neighbour displaced by N(0, lateral_px)
     (rounded), so depth edges jitter by about a pixel while flat surfaces stay put;
  2. axial noise: z + N(0, sigma_z(z)), sigma_z(z) = a + b (z - z0)^2 (Nguyen, Izadi, Lovell 2012:
     a = 1.2 mm, b = 1.9 mm/m^2, z0 = 0.4 m);
  3. dropouts: pixels next to a depth discontinuity (occluding edges, where a real structured-light
     or stereo sensor loses the pattern), random holes (small blobs) and isolated pixels, and dark
     low-albedo surfaces (``dark`` mask) lose their depth with the given probabilities;
  4. range limits and quantisation to the depth scale (uint16, 0 = no depth).

Colour (``color_image``): exposure gain jitter, a mild optical blur, signal-dependent shot noise
plus read noise, 8-bit quantisation.

Every function takes the random generator explicitly; same inputs + same generator state give
the same output.
"""

from __future__ import annotations

import cv2
import numpy as np


def axial_sigma(z: np.ndarray, a: float = 0.0012, b: float = 0.0019, z0: float = 0.4) -> np.ndarray:
    """Axial (along the optical axis) depth noise standard deviation (m) at depth z (m)."""
    z = np.asarray(z, float)
    return a + b * (z - z0) ** 2


def lateral_jitter(depth: np.ndarray, rng: np.random.Generator, sigma_px: float) -> np.ndarray:
    """Each pixel takes the value of a neighbour at a N(0, sigma_px) offset (nearest pixel)."""
    h, w = depth.shape
    if sigma_px <= 0:
        return depth.copy()
    dx = np.rint(rng.standard_normal((h, w), dtype=np.float32) * np.float32(sigma_px))
    dy = np.rint(rng.standard_normal((h, w), dtype=np.float32) * np.float32(sigma_px))
    gx, gy = np.meshgrid(np.arange(w, dtype=np.float32), np.arange(h, dtype=np.float32))
    return cv2.remap(
        depth.astype(np.float32), gx + dx, gy + dy, cv2.INTER_NEAREST, borderMode=cv2.BORDER_REPLICATE
    )


def edge_mask(depth: np.ndarray, jump: float, width_px: int = 1) -> np.ndarray:
    """Pixels within ``width_px`` of a depth discontinuity larger than ``jump`` metres (or of a
    pixel without depth)."""
    d = depth.astype(np.float32)
    k = np.ones((3, 3), np.uint8)
    big = cv2.dilate(d, k) - cv2.erode(d, k)
    edge = (big > jump) | (cv2.dilate((d <= 0).astype(np.uint8), k) > 0)
    if width_px > 1:
        edge = cv2.dilate(edge.astype(np.uint8), np.ones((2 * width_px - 1,) * 2, np.uint8)) > 0
    return edge


def hole_mask(
    shape: tuple[int, int],
    rng: np.random.Generator,
    mean_holes: float,
    radius_px: tuple[float, float],
    pixel_rate: float,
) -> np.ndarray:
    """Random missing-depth blobs (ellipses, Poisson count) and isolated missing pixels."""
    h, w = shape
    mask = np.zeros((h, w), np.uint8)
    for _ in range(rng.poisson(mean_holes)):
        c = (int(rng.integers(w)), int(rng.integers(h)))
        ax = (int(rng.uniform(*radius_px)), int(rng.uniform(*radius_px)))
        cv2.ellipse(mask, c, ax, float(rng.uniform(0, 180)), 0, 360, 1, -1)
    return (mask > 0) | (rng.random((h, w), dtype=np.float32) < pixel_rate)


def depth_image(
    z: np.ndarray,
    rng: np.random.Generator,
    dark: np.ndarray | None = None,
    *,
    depth_scale: float = 1000.0,
    sigma_a: float = 0.0012,
    sigma_b: float = 0.0019,
    sigma_z0: float = 0.4,
    lateral_px: float = 0.8,
    edge_jump: float = 0.02,
    edge_dropout: float = 0.5,
    mean_holes: float = 3.0,
    hole_radius_px: tuple[float, float] = (2.0, 7.0),
    pixel_dropout: float = 0.002,
    dark_dropout: float = 0.7,
    min_range: float = 0.2,
    max_range: float = 1.5,
) -> np.ndarray:
    """Ideal z-depth (H, W) metres (0 = nothing) -> the sensor's uint16 depth image.

    Args:
        z: z-depth along the optical axis (not the ray length), metres.
        rng: random generator (the only source of randomness).
        dark: optional bool (H, W) mask of dark, low-return surfaces.
    """
    z = np.asarray(z, np.float32)
    zj = lateral_jitter(z, rng, lateral_px)
    valid = zj > 0
    noisy = zj + rng.standard_normal(z.shape, dtype=np.float32) * axial_sigma(
        zj, sigma_a, sigma_b, sigma_z0
    ).astype(np.float32)
    drop = ~valid | (noisy < min_range) | (noisy > max_range)
    drop |= edge_mask(zj, edge_jump) & (rng.random(z.shape, dtype=np.float32) < edge_dropout)
    drop |= hole_mask(z.shape, rng, mean_holes, hole_radius_px, pixel_dropout)
    if dark is not None:
        drop |= dark & (rng.random(z.shape, dtype=np.float32) < dark_dropout)
    q = np.rint(np.where(drop, 0.0, noisy) * depth_scale)
    return np.clip(q, 0, 65535).astype(np.uint16)


def color_image(
    rgb: np.ndarray,
    rng: np.random.Generator,
    *,
    exposure_jitter: float = 0.04,
    blur_sigma: float = 0.6,
    shot_noise: float = 0.6,
    read_noise: float = 1.5,
) -> np.ndarray:
    """Ideal rendered RGB (H, W, 3) uint8 -> the sensor's colour image (uint8).

    Noise standard deviation per pixel (8-bit units): sqrt(shot_noise * I + read_noise^2).
    """
    img = rgb.astype(np.float32) * np.float32(1.0 + rng.uniform(-exposure_jitter, exposure_jitter))
    if blur_sigma > 0:
        img = cv2.GaussianBlur(img, (0, 0), blur_sigma)
    sigma = np.sqrt(shot_noise * np.maximum(img, 0.0) + read_noise**2)
    img = img + rng.standard_normal(img.shape, dtype=np.float32) * sigma
    return np.clip(np.rint(img), 0, 255).astype(np.uint8)
