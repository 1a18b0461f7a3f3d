"""2D orientation maps on synthetic images whose line directions are known."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
import torch

from hairbot.perception.orientation import (
    OrientationConfig,
    OrientationEstimator,
    estimate_orientation_torch,
    gabor_bank,
    orientation_to_rgb,
)

H, W = 48, 64
BORDER = 8  # px: the filters' half width, where reflected borders bend the estimate


def line_error_deg(a: np.ndarray, b: float) -> np.ndarray:
    """Angle between image lines at a and b (period pi), degrees."""
    return np.degrees(np.abs((a - b + math.pi / 2) % math.pi - math.pi / 2))


def stripes(theta: float, period: float = 4.3) -> np.ndarray:
    y, x = np.mgrid[0:H, 0:W].astype(np.float64)
    v = -x * math.sin(theta) + y * math.cos(theta)
    return (0.5 + 0.4 * np.cos(2 * math.pi * v / period)).astype(np.float32)


def hair_lines(theta: float, seed: int = 0, spacing: float = 5.0) -> np.ndarray:
    """Thin bright antialiased lines at angle theta, jittered spacing, on a dark background (4x supersampled)."""
    rng = np.random.default_rng(seed)
    img = np.full((H * 4, W * 4), 0.3, np.float32)
    d = np.array([math.cos(theta), math.sin(theta)])
    n = np.array([-d[1], d[0]])
    c = np.array([W * 2, H * 2])
    for off in np.arange(-200, 200, spacing * 4):
        o = off + rng.uniform(-3, 3)
        a, b = c + n * o - d * 400, c + n * o + d * 400
        pa, pb = tuple(int(v * 16) for v in a), tuple(int(v * 16) for v in b)
        cv2.line(img, pa, pb, float(rng.uniform(0.6, 0.9)), 4, cv2.LINE_AA, 4)
    return cv2.resize(img, (W, H), interpolation=cv2.INTER_AREA)


@pytest.fixture(scope="module")
def estimator() -> OrientationEstimator:
    return OrientationEstimator()


@pytest.mark.parametrize("deg", [0.0, 17.0, 45.0, 90.0, 123.4, 170.0])
def test_stripes_give_their_angle(estimator, deg):
    theta = math.radians(deg)
    m = estimator.estimate(stripes(theta))
    err = line_error_deg(m.angle[BORDER:-BORDER, BORDER:-BORDER], theta)
    assert err.max() < 2.0
    assert (m.angle >= 0).all() and (m.angle < math.pi).all()


@pytest.mark.parametrize("deg", [5.0, 30.0, 60.0, 135.0])
def test_hair_like_lines_within_a_few_degrees(estimator, deg):
    theta = math.radians(deg)
    m = estimator.estimate(hair_lines(theta, seed=int(deg)))
    inner = (slice(BORDER, -BORDER), slice(BORDER, -BORDER))
    err, conf = line_error_deg(m.angle[inner], theta), m.confidence[inner]
    assert np.median(err) < 3.0
    assert (err * conf).sum() / conf.sum() < 3.5  # confident pixels are the accurate ones


def test_confidence_is_zero_on_flat_and_outside_the_mask(estimator):
    flat = estimator.estimate(np.full((H, W), 0.5, np.float32))
    assert np.abs(flat.confidence).max() < 1e-6
    mask = np.zeros((H, W), bool)
    mask[10:30, 10:40] = True
    m = estimator.estimate(stripes(0.3), mask)
    # The even filter's |response| follows the stripes' phase, so the confidence is high on average, not everywhere.
    assert (m.confidence[~mask] == 0).all() and m.confidence[mask].mean() > 0.05


def test_uint8_rgb_equals_float_gray(estimator):
    gray = stripes(1.0)
    rgb = np.repeat((gray * 255 + 0.5).astype(np.uint8)[..., None], 3, axis=-1)
    a, b = estimator.estimate(rgb), estimator.estimate(np.round(gray * 255) / 255)
    assert line_error_deg(a.angle, 0.0).shape == (H, W)
    np.testing.assert_allclose(a.confidence, b.confidence, atol=1e-4)


def test_kernels_are_zero_mean_and_rotate():
    bank = gabor_bank(OrientationConfig(num_angles=8))
    assert bank.shape == (8, 17, 17)
    np.testing.assert_allclose(bank.sum((1, 2)), 0.0, atol=1e-6)
    # The 90-degree kernel is the 0-degree kernel transposed (x <-> y).
    np.testing.assert_allclose(bank[4], bank[0].T, atol=1e-6)


def test_torch_path_matches_opencv(estimator):
    images = np.stack([stripes(0.4), hair_lines(2.0)])
    angle, conf = estimate_orientation_torch(torch.as_tensor(images))
    for i, image in enumerate(images):
        m = estimator.estimate(image)
        inner = (slice(BORDER, -BORDER), slice(BORDER, -BORDER))
        err = line_error_deg(angle[i].numpy()[inner], 0) - line_error_deg(m.angle[inner], 0)
        assert np.median(np.abs(err)) < 1e-2
        np.testing.assert_allclose(conf[i].numpy()[inner], m.confidence[inner], rtol=1e-3, atol=1e-5)


def test_colour_picture(estimator):
    m = estimator.estimate(stripes(0.7))
    rgb = orientation_to_rgb(m)
    assert rgb.shape == (H, W, 3) and rgb.dtype == np.uint8


def test_bad_config_is_a_config_error():
    from hairbot.errors import ConfigError

    with pytest.raises(ConfigError, match="dog_sigmas"):
        OrientationConfig(dog_sigmas=(10.0, 0.4)).validate()
