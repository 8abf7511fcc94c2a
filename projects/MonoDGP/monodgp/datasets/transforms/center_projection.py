# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""How a 3D centre becomes the projected-centre and depth targets.

A KITTI projection matrix ``P`` (3x4) has ``P[2] = (0, 0, 1, P[2, 3])``
with ``P[2, 3]`` about 2.7 mm, so the homogeneous coordinate of a point
``X`` is ``w = z + P[2, 3]``, not its camera-frame depth ``z``. The two
conventions:

- ``'camera_z'``: the official MonoDGP ``Calibration.rect_to_img``
  (``lib/datasets/kitti/kitti_utils.py`` of
  https://github.com/PuFanqi23/MonoDGP): ``(u, v) = P[:2] . [X, 1] / z``,
  depth ``z``. The official decoding ``x = (u - cu) z / fu + tx`` inverts
  it exactly.
- ``'homogeneous'``: mmdet3d's ``points_cam2img`` (what its KITTI converter
  writes into ``center_2d`` and ``depth`` of the infos):
  ``(u, v) = P[:2] . [X, 1] / w``, depth ``w``.

They differ by ``u * P[2, 3] / z`` pixels (0.07 px for a car at 25 m in the
image centre, 0.7 px near the image edge at 2-3 m) and by ``P[2, 3]`` in
depth.
"""
from typing import Tuple

import numpy as np

__all__ = [
    'CAMERA_Z', 'HOMOGENEOUS', 'CENTER_PROJECTIONS', 'CENTER_PROJECTION_KEY',
    'check_center_projection', 'projection_divisor', 'project_centers'
]

#: Divide by the camera-frame depth z (official).
CAMERA_Z = 'camera_z'
#: Divide by the homogeneous coordinate P[2] . [X, 1] (mmdet3d).
HOMOGENEOUS = 'homogeneous'
CENTER_PROJECTIONS = (CAMERA_Z, HOMOGENEOUS)
#: Key of the convention in the pipeline results; transforms that move
#: 3D boxes against ``centers_2d`` (the flip) read it.
CENTER_PROJECTION_KEY = 'center_projection'
#: Column of z in camera coordinates.
Z_COL = 2


def check_center_projection(mode: str) -> str:
    """Return ``mode`` if it is a known convention.

    Raises:
        ValueError: If it is not one of :data:`CENTER_PROJECTIONS`.
    """
    if mode not in CENTER_PROJECTIONS:
        raise ValueError(f'center_projection must be one of '
                         f'{CENTER_PROJECTIONS}, got {mode!r}')
    return mode


def projection_divisor(points: np.ndarray, cam2img: np.ndarray,
                       mode: str) -> Tuple[np.ndarray, np.ndarray]:
    """The divisor of the projection as ``offset + slope * x``.

    The divisor is linear in the point's x for fixed y and z, which the
    flip uses to move a box along x onto a given image column.

    Args:
        points (np.ndarray): float64 camera points, shape (N, 3).
        cam2img (np.ndarray): float64 projection, shape (3, 4).
        mode (str): One of :data:`CENTER_PROJECTIONS`.

    Returns:
        tuple[np.ndarray]: ``offset`` (N, ) and ``slope`` (scalar array):
        the divisor is ``offset + slope * x``.
    """
    check_center_projection(mode)
    if mode == CAMERA_Z:
        return points[:, Z_COL], np.zeros(())
    homog = points @ cam2img[2, :3] + cam2img[2, 3]
    return homog - cam2img[2, 0] * points[:, 0], np.asarray(cam2img[2, 0])


def project_centers(points: np.ndarray, cam2img,
                    mode: str) -> Tuple[np.ndarray, np.ndarray]:
    """Project camera points to image points and their depth targets.

    Args:
        points (np.ndarray): Camera points (e.g. gravity centres), shape
            (N, 3).
        cam2img (list | np.ndarray): 3x4 or 4x4 projection matrix.
        mode (str): One of :data:`CENTER_PROJECTIONS`.

    Returns:
        tuple[np.ndarray]: float64 ``centers`` (N, 2) in pixels and
        float64 ``depths`` (N, ): the divisor (``z`` or ``w``).
    """
    points = np.asarray(points, np.float64).reshape(-1, 3)
    proj = np.asarray(cam2img, np.float64)[:3, :4]
    offset, slope = projection_divisor(points, proj, mode)
    divisor = offset + slope * points[:, 0]
    image = points @ proj[:2, :3].T + proj[:2, 3]
    return image / divisor[:, None], divisor
