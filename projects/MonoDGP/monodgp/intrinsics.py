# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Camera intrinsics that can be a camera, for the image they come with,
and the calibration inputs of single-image inference.

:func:`load_cam2img` reads the intrinsics of ``tools/infer.py``: a KITTI
calib file (its ``P2`` line, or ``P_rect_02`` of a raw
``calib_cam_to_cam.txt``), a text file holding only a 3x3 or 3x4 matrix,
or numbers; the lines are read by ``kitti_io.py``'s helpers.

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
import os.path as osp
import warnings
from typing import Optional, Sequence, Tuple

import numpy as np

from .errors import InputError
from .kitti_io import KittiFormatError, keyed_lines, numbers_of

__all__ = [
    'CalibError', 'CalibWarning', 'check_intrinsics', 'check_image_fits',
    'CAM2IMG_KEYS', 'cam2img_from_numbers', 'read_cam2img_file',
    'load_cam2img'
]

#: Keys of a calib file holding the left colour camera's projection:
#: ``P2`` (object benchmark) or ``P_rect_02`` (raw ``calib_cam_to_cam``).
CAM2IMG_KEYS = ('P2', 'P_rect_02')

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


def cam2img_from_numbers(numbers: Sequence[float],
                         source: str = 'calib matrix') -> np.ndarray:
    """The 4x4 ``cam2img`` of a 3x3 or 3x4 matrix given row by row.

    Args:
        numbers (Sequence[float]): 9 (3x3 ``K``) or 12 (3x4 ``P``) numbers.
        source (str): Named in errors. Defaults to 'calib matrix'.

    Returns:
        np.ndarray: float64 (4, 4), last row (0, 0, 0, 1).

    Raises:
        CalibError: If there are not 9 or 12 numbers, or they cannot be a
            camera (:func:`check_intrinsics`).
    """
    values = np.asarray(numbers, dtype=np.float64).reshape(-1)
    if values.size not in (9, 12):
        raise CalibError(
            f'{source}: expected 9 (3x3) or 12 (3x4) numbers for the camera '
            f'intrinsics, got {values.size}')
    mat = values.reshape(3, -1)
    cam2img = np.eye(4)
    cam2img[:3, :mat.shape[1]] = mat
    return check_intrinsics(cam2img, source)


def read_cam2img_file(path: str) -> np.ndarray:
    """The 4x4 ``cam2img`` of a calibration text file: a KITTI calib file
    (a :data:`CAM2IMG_KEYS` line) or a file holding only a 3x3 or 3x4
    matrix (9 or 12 numbers separated by spaces, commas or new lines;
    brackets are ignored).

    Args:
        path (str): The file.

    Returns:
        np.ndarray: float64 (4, 4).

    Raises:
        CalibError: If the file is missing, unreadable or malformed.
    """
    if not osp.isfile(path):
        raise CalibError(f'Calibration file {path!r} does not exist')
    try:
        with open(path, encoding='utf-8') as f:
            text = f.read()
        if not text.strip():
            raise CalibError(f'Calibration file {path!r} is empty')
        keyed = keyed_lines(path)
        if not keyed:
            return cam2img_from_numbers(numbers_of(text, path),
                                        f'Calibration file {path!r}')
        for key in CAM2IMG_KEYS:
            if key in keyed:
                lineno, rest = keyed[key]
                return cam2img_from_numbers(
                    numbers_of(rest, path, lineno),
                    f'Calibration file {path!r}, line {key!r}')
    except (OSError, UnicodeDecodeError, KittiFormatError) as err:
        raise CalibError(f'Calibration file {path!r}: {err}') from err
    raise CalibError(
        f'Calibration file {path!r} has no {" or ".join(CAM2IMG_KEYS)} line '
        f'(found: {", ".join(sorted(keyed)) or "none"})')


def load_cam2img(calib: Optional[str] = None,
                 matrix: Optional[Sequence[float]] = None) -> np.ndarray:
    """The 4x4 ``cam2img`` of a calib file or of numbers (exactly one).

    Args:
        calib (str, optional): Calibration file, see
            :func:`read_cam2img_file`.
        matrix (Sequence[float], optional): 9 or 12 numbers, row by row.

    Returns:
        np.ndarray: float64 (4, 4).

    Raises:
        CalibError: If neither or both are given, or they are malformed.
    """
    if (calib is None) == (matrix is None):
        raise CalibError(
            'Give exactly one of a calibration file (--calib) or a matrix '
            '(--calib-matrix)')
    if calib is not None:
        return read_cam2img_file(calib)
    return cam2img_from_numbers(matrix, '--calib-matrix')
