# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Shared helpers of the Waymo tests: the front-camera config, mmdet3d's
Waymo fixture (``tests/data/waymo/kitti_format``) as a data root, and the
official op's recorded cases (``tests/data/waymo/official_op_cases.*``)."""
import os.path as osp
import shutil

import cv2
import numpy as np

from model_utils import DATA, REPO
from waymo_official_cases import \
    load_official_cases

CONFIG = osp.join(REPO, 'projects/MonoDGP/configs/monodgp_waymo.py')
FIXTURE = osp.join(DATA, 'waymo', 'kitti_format')
IMAGE_HW = (1280, 1920)
IMAGES = ('0000000.jpg', '1000000.jpg')
WAYMO_DATA = osp.join(DATA, 'waymo')
#: case name -> (predictions, ground truths, IoU thresholds, the official
#: op's AP / APH), as ``tests/waymo_official_cases.py`` wrote
CASES = load_official_cases(osp.join(WAYMO_DATA, 'official_op_cases.npz'),
                            osp.join(WAYMO_DATA, 'official_op_cases.json'))


def waymo_data_root(tmp_path_factory) -> str:
    """The mmdet3d fixture infos plus random front-camera images."""
    root = tmp_path_factory.mktemp('waymo')
    for name in ('waymo_infos_train.pkl', 'waymo_infos_val.pkl'):
        shutil.copy(osp.join(FIXTURE, name), root / name)
    img_dir = root / 'training' / 'image_0'
    img_dir.mkdir(parents=True)
    rng = np.random.default_rng(0)
    for name in IMAGES:
        cv2.imwrite(str(img_dir / name),
                    rng.integers(0, 255, IMAGE_HW + (3, ), np.uint8))
    return str(root) + '/'


def max_diff(ours, theirs):
    """The largest absolute difference of two metric dicts (same keys)."""
    assert set(ours) == set(theirs)
    return max(abs(ours[k] - theirs[k]) for k in theirs)
