# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""The training pipeline's outputs on demo frames, as pictures a person can
look at: network input, 2D boxes (green), projected 3D boxes (red) and the
region mask (blue tint). Set MONODGP_PIPELINE_VIS_DIR to keep them."""
import os
import os.path as osp

import cv2
import numpy as np
import pytest
from mmengine.config import Config
from mmengine.registry import DefaultScope

from model_utils import make_demo_set
import projects.MonoDGP.monodgp  # noqa: F401
from projects.MonoDGP.monodgp.datasets import MonoDGPKittiDataset
from projects.MonoDGP.monodgp.datasets.transforms.center_projection import \
    project_centers

DATA_CFG = 'projects/MonoDGP/configs/_base_/datasets/kitti-mono3d-monodgp.py'
NUM_PICTURES = 6


def project(points, cam2img, trans_mat):
    """Camera points (n, 3) -> network-input pixels (n, 2)."""
    cam2img = np.asarray(cam2img, np.float64)
    uvw = points @ cam2img[:3, :3].T + cam2img[:3, 3]
    uv1 = np.concatenate([uvw[:, :2] / uvw[:, 2:], np.ones((len(uvw), 1))],
                         1)
    return (uv1 @ np.asarray(trans_mat, np.float64).T)[:, :2]


def draw(sample) -> np.ndarray:
    """One packed training sample as a BGR picture."""
    img = sample['inputs']['img'].permute(1, 2, 0).numpy().copy()
    data = sample['data_samples']
    meta = data.metainfo
    mask = data.gt_region_mask.numpy().astype(bool)
    img[mask] = (0.6 * img[mask] + 0.4 * np.array([255, 0, 0])).astype(
        np.uint8)
    for x1, y1, x2, y2 in data.gt_instances.bboxes.numpy().astype(int):
        cv2.rectangle(img, (x1, y1), (x2, y2), (0, 255, 0), 1)
    corners = data.gt_instances_3d.bboxes_3d.corners.numpy()
    edges = [(0, 1), (1, 2), (2, 3), (3, 0), (4, 5), (5, 6), (6, 7), (7, 4),
             (0, 4), (1, 5), (2, 6), (3, 7)]
    for box in corners:
        if (box[:, 2] < 0.5).any():
            continue
        uv = project(box, meta['ori_cam2img'], meta['trans_mat']).astype(int)
        for a, b in edges:
            cv2.line(img, tuple(uv[a]), tuple(uv[b]), (0, 0, 255), 1)
    return img


@pytest.fixture(scope='module')
def demo_dataset(tmp_path_factory):
    root = str(tmp_path_factory.mktemp('demo_pipeline'))
    make_demo_set(root, num_train=8, num_val=2, num_test=1)
    cfg = Config.fromfile(DATA_CFG)
    DefaultScope.get_instance('pipeline-pictures', scope_name='mmdet3d')
    return MonoDGPKittiDataset(
        data_root=root, ann_file='kitti_infos_train.pkl',
        data_prefix=dict(img='training/image_2'),
        pipeline=cfg.train_pipeline_3class,
        metainfo=dict(classes=cfg.class_names),
        modality=dict(use_lidar=False, use_camera=True),
        load_type='fov_image_based', box_type_3d='Camera')


def test_training_pipeline_pictures(demo_dataset, tmp_path):
    out_dir = os.environ.get('MONODGP_PIPELINE_VIS_DIR', str(tmp_path))
    os.makedirs(out_dir, exist_ok=True)
    np.random.seed(0)
    for index in range(NUM_PICTURES):
        sample = demo_dataset[index]
        data = sample['data_samples']
        meta = data.metainfo
        gt3d = data.gt_instances_3d
        # the projected 3D centres (official: divided by z) are the
        # centres_2d targets, and every target centre lies inside its 2D
        # box and the region mask
        uv, _ = project_centers(gt3d.bboxes_3d.gravity_center.numpy(),
                                meta['ori_cam2img'], 'camera_z')
        trans = np.asarray(meta['trans_mat'], np.float64)
        centres = uv @ trans[:2, :2].T + trans[:2, 2]
        assert np.allclose(centres, gt3d.centers_2d.numpy(), atol=1e-3)
        boxes = data.gt_instances.bboxes.numpy()
        assert (centres[:, 0] >= boxes[:, 0] - 1e-3).all()
        assert (centres[:, 0] <= boxes[:, 2] + 1e-3).all()
        mask = data.gt_region_mask.numpy()
        rows, cols = centres[:, 1].astype(int), centres[:, 0].astype(int)
        assert mask[rows, cols].all()
        picture = draw(sample)
        assert picture.shape == (384, 1280, 3)
        path = osp.join(out_dir, f'pipeline_{index:02d}.png')
        assert cv2.imwrite(path, picture)
    assert len(os.listdir(out_dir)) >= NUM_PICTURES
