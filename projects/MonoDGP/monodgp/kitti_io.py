# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""KITTI's file conventions, in one place for the converter, the datasets,
the metric, the demo renderer and the inference API: class names, camera
keys, the calibration files (reading and writing) and the text-line
helpers whose errors name the file and line.

Label files are read by ``converters/kitti_mono.py`` (into mmdet3d's
annotation arrays) and result lines are written by
``evaluation/kitti_metric.py``; both build on the helpers here.
"""
import math
import os.path as osp
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

from .errors import InputError

__all__ = [
    'KITTI_CLASSES', 'MONO3D_CLASSES', 'EVAL_CLASSES', 'CAM_KEY', 'CAM_KEYS',
    'CALIB_KEYS', 'CALIB_FLOAT_FORMAT', 'KittiFormatError', 'file_location',
    'check_file', 'read_fields', 'to_floats', 'keyed_lines', 'numbers_of',
    'parse_calib_file', 'format_calib'
]

#: Object classes of ``label_2`` files (besides ``DontCare``).
KITTI_CLASSES = ('Pedestrian', 'Cyclist', 'Car', 'Van', 'Truck',
                 'Person_sitting', 'Tram', 'Misc')
#: mmdet3d's three KITTI classes, in its label order (the configs' classes).
MONO3D_CLASSES = ('Pedestrian', 'Cyclist', 'Car')
#: Class indices of KITTI's evaluation (``clean_data`` of ``eval.py``).
EVAL_CLASSES = ('Car', 'Pedestrian', 'Cyclist')
#: The left colour camera, whose image and ``P2`` the monocular model uses.
CAM_KEY = 'CAM2'
#: Every camera of a KITTI frame, as mmdet3d's infos name them.
CAM_KEYS = ('CAM0', 'CAM1', 'CAM2', 'CAM3')
#: Entries of a ``calib/*.txt`` file and their number of values.
CALIB_KEYS = {
    'P0': 12,
    'P1': 12,
    'P2': 12,
    'P3': 12,
    'R0_rect': 9,
    'Tr_velo_to_cam': 12,
    'Tr_imu_to_velo': 12
}
#: How :func:`format_calib` writes a value.
CALIB_FLOAT_FORMAT = '%.12e'


class KittiFormatError(InputError, ValueError):
    """A KITTI input file is missing or malformed.

    The message names the file and, where one applies, the line number.
    """


def file_location(path: str, lineno: Optional[int] = None) -> str:
    """``file[:line]`` for error messages."""
    return f'{path}:{lineno}' if lineno is not None else str(path)


def check_file(path: str, kind: str, listed_in: Optional[str]) -> None:
    """Raise :class:`KittiFormatError` if ``path`` is not a file.

    Args:
        path (str): The file.
        kind (str): What it is (``'calib'``, ``'label'``, ...).
        listed_in (str, optional): Where the frame was listed.
    """
    if not osp.isfile(path):
        ref = f' (listed in {listed_in})' if listed_in else ''
        raise KittiFormatError(f'{path}: {kind} file not found{ref}')


def read_fields(path: str) -> List[Tuple[int, List[str]]]:
    """The non-blank lines of a text file as (1-based lineno, fields)."""
    with open(path, 'r') as f:
        lines = f.read().splitlines()
    return [(i, line.split()) for i, line in enumerate(lines, 1)
            if line.strip()]


def to_floats(fields: Sequence[str], path: str, lineno: int) -> List[float]:
    """Fields as floats; a non-number or a non-finite one (``nan``,
    ``inf``, which ``float`` accepts) raises naming the file and line."""
    try:
        values = [float(v) for v in fields]
    except ValueError as e:
        raise KittiFormatError(f'{file_location(path, lineno)}: {e}') from None
    for field, value in zip(fields, values):
        if not math.isfinite(value):
            raise KittiFormatError(f'{file_location(path, lineno)}: '
                                   f'non-finite number {field!r}')
    return values


def keyed_lines(path: str) -> Dict[str, Tuple[int, str]]:
    """``{key: (lineno, rest)}`` of the ``key: values`` lines of a text
    file (a KITTI calib file: ``P2: ...``; raw ``calib_cam_to_cam``:
    ``P_rect_02: ...``); lines without a key are left out."""
    with open(path, 'r', encoding='utf-8') as f:
        lines = f.read().splitlines()
    found = {}
    for lineno, line in enumerate(lines, 1):
        key, sep, rest = line.partition(':')
        if sep and key.strip() and ' ' not in key.strip():
            found[key.strip()] = (lineno, rest)
    return found


def numbers_of(text: str, path: str,
               lineno: Optional[int] = None) -> List[float]:
    """The numbers of ``text``: separated by white space, commas or
    semicolons, brackets ignored; a non-number or a non-finite one raises
    naming the file and line (:func:`to_floats`)."""
    tokens = text.replace(',', ' ').replace(';', ' ').split()
    tokens = [t.strip('[]()') for t in tokens]
    return to_floats([t for t in tokens if t], path, lineno)


def _extend_matrix(mat: np.ndarray) -> np.ndarray:
    """Pad a 3x3 or 3x4 matrix to a 4x4 homogeneous one."""
    out = np.eye(4, dtype=np.float64)
    out[:mat.shape[0], :mat.shape[1]] = mat
    return out


def parse_calib_file(path: str,
                     listed_in: Optional[str] = None) -> Dict[str, np.ndarray]:
    """Parse a KITTI object ``calib/*.txt`` file.

    Args:
        path (str): Path of the calibration file.
        listed_in (str, optional): Where the frame was listed (used in the
            message of a missing-file error). Defaults to None.

    Returns:
        dict[str, np.ndarray]: Every :data:`CALIB_KEYS` entry as a float64
        4x4 matrix.

    Raises:
        KittiFormatError: If the file is missing, a line has the wrong number
            of values or a required key is absent.
    """
    check_file(path, 'calib', listed_in)
    lines = keyed_lines(path)
    missing = [k for k in CALIB_KEYS if k not in lines]
    if missing:
        raise KittiFormatError(f'{path}: missing calib entries {missing}')
    calib = {}
    for key, size in CALIB_KEYS.items():
        lineno, text = lines[key]
        values = numbers_of(text, path, lineno)
        if len(values) != size:
            raise KittiFormatError(
                f'{file_location(path, lineno)}: {key} needs {size} values, '
                f'got {len(values)}')
        calib[key] = _extend_matrix(np.array(values).reshape(3, -1))
    return calib


def format_calib(calib: Dict[str, np.ndarray]) -> str:
    """A calibration as a KITTI ``calib/%06d.txt`` file body.

    Args:
        calib (dict[str, np.ndarray]): Every :data:`CALIB_KEYS` entry (3x4,
            ``R0_rect`` 3x3).

    Returns:
        str: One ``KEY: v1 v2 ...`` line per entry, single-space separated.
    """
    lines = []
    for key in CALIB_KEYS:
        values = np.asarray(calib[key], dtype=np.float64).reshape(-1)
        lines.append(key + ': ' +
                     ' '.join(CALIB_FLOAT_FORMAT % v for v in values))
    return '\n'.join(lines) + '\n'
