# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""MonoDGPPhotoMetricDistortion (``datasets/transforms/photometric.py``):
the official casts, channel order and ranges.

The objects, results and images are the in-memory fixtures of
``transform_utils``; the expected values are written from the official
MonoDGP rules, not taken from the code under test.
"""
import numpy as np

from projects.MonoDGP.monodgp.datasets import MonoDGPPhotoMetricDistortion
from transform_utils import random_image


def test_photometric_brightness_casts_without_clipping(monkeypatch):
    # coins: brightness on, contrast-first mode off, every other step off
    coins = iter([1, 0, 0, 0, 0, 0])
    monkeypatch.setattr(np.random, 'randint', lambda n: next(coins))
    monkeypatch.setattr(np.random, 'uniform', lambda lo, hi: 10.0)
    img = np.zeros((4, 4, 3), np.uint8)
    img[..., 0], img[..., 1], img[..., 2] = 250, 100, 5
    out = MonoDGPPhotoMetricDistortion()(dict(img=img.copy()))['img']
    assert out.dtype == np.uint8 and out.shape == img.shape
    # +10, an HSV round trip (float error, truncated by the cast), then
    # the unclipped uint8 cast: 250 + 10 = 260 wraps (to 4 on x86-64)
    assert set(np.unique(out[..., 1])) <= {109, 110}
    assert set(np.unique(out[..., 2])) <= {14, 15}
    assert set(np.unique(out[..., 0])) <= {3, 4}
    coins = iter([1, 0, 0, 0, 0, 0])
    out_clip = MonoDGPPhotoMetricDistortion(clip=True)(
        dict(img=img.copy()))['img']
    assert np.all(out_clip[..., 0] == 255)


def test_photometric_permutation_acts_on_the_official_rgb_array(monkeypatch):
    # only the channel permutation fires, with order (1, 0, 2) of the RGB
    # array: official RGB -> (G, R, B); stored as BGR: (B, R, G)
    # draws: brightness, mode, saturation, hue, contrast, permute, order
    draws = iter([0, 0, 0, 0, 0, 1, 2])
    monkeypatch.setattr(np.random, 'randint', lambda n: next(draws))
    img = np.zeros((2, 2, 3), np.uint8)
    img[..., 0], img[..., 1], img[..., 2] = 10, 20, 30  # B, G, R
    out = MonoDGPPhotoMetricDistortion()(dict(img=img.copy()))['img']
    # (the HSV round trip may lose 1 to the truncating cast)
    np.testing.assert_allclose(out[0, 0], [10, 30, 20], atol=1)


def test_photometric_seeded_ranges():
    img = random_image(1, (32, 48))
    for seed in range(5):
        np.random.seed(seed)
        out = MonoDGPPhotoMetricDistortion()(dict(img=img.copy()))['img']
        assert out.dtype == np.uint8 and out.shape == img.shape
