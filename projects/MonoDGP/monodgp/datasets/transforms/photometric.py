# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Photometric distortion with the official MonoDGP recipe.

Re-implements the behaviour of ``lib/datasets/kitti/pd.py``
(``PhotometricDistort``, from ssd.pytorch) of the official MonoDGP repo
https://github.com/PuFanqi23/MonoDGP.
"""
from typing import Tuple

import cv2
import numpy as np
from mmcv.transforms import BaseTransform
from mmdet3d.registry import TRANSFORMS

__all__ = ['MonoDGPPhotoMetricDistortion']

#: Probability of each random step (``np.random.randint(2)`` in pd.py).
STEP_PROB = 0.5
#: Hue is in degrees for float32 images in OpenCV's HSV.
HUE_PERIOD = 360.0
#: Channel orders the lighting-noise step draws from (uniformly).
CHANNEL_PERMUTATIONS = ((0, 1, 2), (0, 2, 1), (1, 0, 2), (1, 2, 0), (2, 0, 1),
                        (2, 1, 0))
#: Indices of the HSV channels.
HUE, SATURATION = 0, 1


def _coin() -> bool:
    """One fair coin flip, drawn as pd.py draws it."""
    return bool(np.random.randint(2))


@TRANSFORMS.register_module()
class MonoDGPPhotoMetricDistortion(BaseTransform):
    """SSD-style photometric distortion as in the official MonoDGP.

    Steps, on a float32 copy of the image, each random step firing with
    probability 0.5:

    1. brightness: add U(-``brightness_delta``, ``brightness_delta``);
    2. by a coin flip, either contrast -> HSV -> saturation -> hue -> BGR or
       HSV -> saturation -> hue -> BGR -> contrast, where contrast multiplies
       by U(``contrast_range``), saturation multiplies the S channel by
       U(``saturation_range``) and hue adds U(-``hue_delta``, ``hue_delta``)
       degrees to H, wrapped once into [0, 360];
    3. a random channel permutation (uniform over the 6 orders);
    4. a cast to uint8 **without clipping**, as the official code does
       (numpy's out-of-range float -> uint8 conversion, which wraps on
       x86-64; NaN becomes 0). Set ``clip=True`` to clip first (not
       official).

    Random numbers are drawn from numpy's global generator in the same
    order as pd.py, so the same numpy state gives the same result.

    Channel order: the official code feeds the RGB array of PIL to
    functions that OpenCV treats as BGR. mmdet3d loads BGR, so this
    transform reverses the channels to RGB, applies the recipe exactly as
    the official code does (HSV conversion on the RGB array read as BGR) and
    reverses them back: the output is the official output image, stored in
    BGR. (Distribution-wise the difference would not matter anyway: a
    swapped R/B reflects the hue circle and the hue shift is symmetric.)

    Not mmdet's ``PhotoMetricDistortion``: that one clips saturation to
    [0, 1] when scaling up and returns float32 without the uint8 cast, so
    it is not the official function.

    Required Keys:

    - img (np.ndarray): BGR uint8 image, shape (H, W, 3).

    Modified Keys:

    - img (np.ndarray): BGR uint8 image, shape (H, W, 3).

    Args:
        brightness_delta (float): Brightness range. Defaults to 32.
        contrast_range (tuple[float, float]): Contrast factor range.
            Defaults to (0.5, 1.5).
        saturation_range (tuple[float, float]): Saturation factor range.
            Defaults to (0.5, 1.5).
        hue_delta (float): Hue shift range in degrees. Defaults to 18.
        clip (bool): Clip to [0, 255] before the uint8 cast. Defaults to
            False (official).
    """

    def __init__(self,
                 brightness_delta: float = 32.,
                 contrast_range: Tuple[float, float] = (0.5, 1.5),
                 saturation_range: Tuple[float, float] = (0.5, 1.5),
                 hue_delta: float = 18.,
                 clip: bool = False) -> None:
        self.brightness_delta = brightness_delta
        self.contrast_range = tuple(contrast_range)
        self.saturation_range = tuple(saturation_range)
        self.hue_delta = hue_delta
        self.clip = clip

    def _contrast(self, img: np.ndarray) -> np.ndarray:
        """Random contrast (multiplicative), in place."""
        if _coin():
            img *= np.random.uniform(*self.contrast_range)
        return img

    def _saturation(self, img: np.ndarray) -> np.ndarray:
        """Random saturation on an HSV image, in place."""
        if _coin():
            img[:, :, SATURATION] *= np.random.uniform(*self.saturation_range)
        return img

    def _hue(self, img: np.ndarray) -> np.ndarray:
        """Random hue shift on an HSV image, wrapped once, in place."""
        if _coin():
            hue = img[:, :, HUE]
            hue += np.random.uniform(-self.hue_delta, self.hue_delta)
            hue[hue > HUE_PERIOD] -= HUE_PERIOD
            hue[hue < 0.0] += HUE_PERIOD
        return img

    def _color_steps(self, img: np.ndarray) -> np.ndarray:
        """Contrast, HSV saturation and hue, in one of the two orders."""
        contrast_first = _coin()
        if contrast_first:
            img = self._contrast(img)
        img = cv2.cvtColor(img, cv2.COLOR_BGR2HSV)
        img = self._hue(self._saturation(img))
        img = cv2.cvtColor(img, cv2.COLOR_HSV2BGR)
        if not contrast_first:
            img = self._contrast(img)
        return img

    def distort(self, img: np.ndarray) -> np.ndarray:
        """Apply the official recipe to an array laid out as the official.

        Args:
            img (np.ndarray): uint8 image, shape (H, W, 3), in the channel
                order the official code sees (RGB).

        Returns:
            np.ndarray: uint8 image of the same shape and channel order.
        """
        img = img.astype(np.float32)
        if _coin():
            img += np.random.uniform(-self.brightness_delta,
                                     self.brightness_delta)
        img = self._color_steps(img)
        if _coin():
            order = CHANNEL_PERMUTATIONS[np.random.randint(
                len(CHANNEL_PERMUTATIONS))]
            img = img[:, :, order]
        if self.clip:
            img = np.clip(img, 0, 255)
        with np.errstate(invalid='ignore', over='ignore'):
            return img.astype(np.uint8)

    def transform(self, results: dict) -> dict:
        """Distort ``results['img']``.

        Args:
            results (dict): Result dict with a BGR uint8 ``img``.

        Returns:
            dict: ``results`` with the distorted image.
        """
        rgb = np.ascontiguousarray(results['img'][:, :, ::-1])
        results['img'] = np.ascontiguousarray(self.distort(rgb)[:, :, ::-1])
        return results

    def __repr__(self) -> str:
        """str: Return a string that describes the module."""
        return (f'{self.__class__.__name__}('
                f'brightness_delta={self.brightness_delta}, '
                f'contrast_range={self.contrast_range}, '
                f'saturation_range={self.saturation_range}, '
                f'hue_delta={self.hue_delta}, clip={self.clip})')
