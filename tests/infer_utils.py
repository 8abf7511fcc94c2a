# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Shared helpers of the single-image inference tests
(``tests/test_apis/test_inference.py``,
``tests/test_tools/test_infer_tool.py``): the KITTI config and 000007
calibration, and the rows of a result txt."""
import os.path as osp

import numpy as np

from model_utils import KITTI_000007, REPO

CONFIG = osp.join(REPO, 'projects/MonoDGP/configs/monodgp_kitti.py')
KITTI_CALIB = osp.join(KITTI_000007, 'training', 'calib', '000007.txt')
#: P2 of that calibration file
KITTI_P2 = np.array(
    [[7.215377e+02, 0.0, 6.095593e+02, 4.485728e+01],
     [0.0, 7.215377e+02, 1.728540e+02, 2.163791e-01],
     [0.0, 0.0, 1.0, 2.745884e-03], [0.0, 0.0, 0.0, 1.0]])
IMG_SHAPE = (375, 1242)  # (h, w), as KITTI
CLASSES = ('Pedestrian', 'Cyclist', 'Car')


def read_result(path):
    """Rows of a KITTI result txt as (name, the 15 numbers after it).

    A result line is the 15 fields of a KITTI label line plus the score:
    ``Class 0.0 0 alpha x1 y1 x2 y2 h w l x y z ry score`` (official) or
    ``Class -1 -1 ...`` (mmdet3d's).
    """
    rows = []
    with open(path) as f:
        for line in f:
            fields = line.split()
            assert len(fields) == 16, line
            rows.append((fields[0], [float(v) for v in fields[1:]]))
    return rows
