# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Camera intrinsics that can be a camera, for the image they come with.

MonoDGP decodes depth and position with ``fu``, ``fv``, ``cu``, ``cv`` and
the translation column of a KITTI-style projection ``P = K [I | t]`` whose
``K`` is upper triangular with last row (0, 0, 1). A matrix that is not of
that form (a zero or negative focal length, a last row such as 0 0 0 or
9 10 11, a non-zero ``K[1, 0]``) gives boxes at absurd places without any
error, so it is refused at the door (:func:`check_intrinsics`), and an image
whose size does not fit the principal point is reported
(:func:`check_image_fits`): a warning when the principal point is off the
image centre by more than :data:`OFF_CENTRE_WARN` of the image size, an
error when it lies outside the image by more than the image's own size.
"""
import warnings
from typing import Sequence, Tuple

import numpy as np

from .errors import InputError

__all__ = [
    'CalibError', 'CalibWarning', 'check_intrinsics', 'check_image_fits'
]

#: Tolerance of the structural zeros and ones of ``K``.
STRUCTURE_ATOL = 1e-6
#: Warn when the principal point is this far (fraction of the image size)
#: from the image centre; KITTI's is within 5 %.
OFF_CENTRE_WARN = 0.25
#: Refuse when it lies outside the image by more than this many image
#: sizes.
OUTSIDE_REFUSE = 1.0


class CalibError(InputError, ValueError):
    """A calibration file or matrix is missing, malformed or cannot be a
    camera; the message names the source (the file, or ``--calib-matrix``).
    """


class CalibWarning(UserWarning):
    """An image whose size does not fit its calibration."""


def check_intrinsics(cam2img: np.ndarray, source: str) -> np.ndarray:
    """Refuse a projection matrix that cannot be a camera.

    Args:
        cam2img (np.ndarray): 3x3, 3x4 or 4x4 projection matrix.
        source (str): Named in the error (a file, a field).

    Returns:
        np.ndarray: ``cam2img`` as float64, unchanged.

    Raises:
        CalibError: If a value is not finite, a focal length is not
            positive, ``K[1, 0]`` is not 0 or the last row of ``K`` is not
            (0, 0, 1).
    """
    mat = np.asarray(cam2img, dtype=np.float64)
    if not np.isfinite(mat).all():
        raise CalibError(f'{source}: the matrix has non-finite values')
    fx, fy = mat[0, 0], mat[1, 1]
    if fx <= 0 or fy <= 0:
        raise CalibError(f'{source}: the focal lengths fx={fx:g}, fy={fy:g} '
                         'must be positive')
    last = mat[2, :3]
    if not np.allclose(last, (0, 0, 1), atol=STRUCTURE_ATOL):
        raise CalibError(
            f'{source}: the last row of the intrinsics is '
            f'{" ".join(f"{v:g}" for v in last)}, not 0 0 1: not a camera '
            'matrix (or not normalised)')
    if abs(mat[1, 0]) > STRUCTURE_ATOL:
        raise CalibError(f'{source}: K[1, 0] = {mat[1, 0]:g} must be 0 (an '
                         'upper triangular camera matrix)')
    return mat


def check_image_fits(cam2img: np.ndarray, image_shape: Sequence[int],
                     source: str) -> Tuple[float, float]:
    """Check that the principal point belongs to an image of this size.

    Args:
        cam2img (np.ndarray): Projection matrix (see
            :func:`check_intrinsics`).
        image_shape (Sequence[int]): (h, w) of the image.
        source (str): Named in the message.

    Returns:
        tuple[float]: The principal point (cu, cv).

    Raises:
        CalibError: If the principal point lies outside the image by more
            than :data:`OUTSIDE_REFUSE` image sizes.

    Warns:
        CalibWarning: If it is off the image centre by more than
            :data:`OFF_CENTRE_WARN` of the image size.
    """
    mat = np.asarray(cam2img, dtype=np.float64)
    height, width = (float(v) for v in image_shape[:2])
    cu, cv = mat[0, 2], mat[1, 2]
    sizes = f'principal point ({cu:.1f}, {cv:.1f}), image {width:g}x' \
        f'{height:g} (w x h)'
    outside = max(-cu / width, cu / width - 1, -cv / height, cv / height - 1)
    if outside > OUTSIDE_REFUSE:
        raise CalibError(
            f'{source}: {sizes}: the principal point is far outside the '
            'image, so this calibration is not the camera of this image')
    off = max(abs(cu / width - 0.5), abs(cv / height - 0.5))
    if off > OFF_CENTRE_WARN:
        warnings.warn(
            f'{source}: {sizes}: the principal point is {off:.0%} of the '
            'image size off its centre; the calibration may belong to an '
            'image of another size (a resized or cropped image needs its '
            'intrinsics scaled or shifted too)', CalibWarning)
    return cu, cv
