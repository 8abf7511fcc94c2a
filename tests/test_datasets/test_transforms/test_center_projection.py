# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""The projected-centre and depth targets on the real KITTI frame 000007.

The expected values are computed here by hand from the label_2 row and P2,
as the official ``Calibration.rect_to_img`` does: the gravity centre
``X = (x, y - h / 2, z)`` projects to ``(u, v) = P2[:2] . [X, 1] / z`` and
the depth target is the label's z (times the crop scale). mmdet3d's
``points_cam2img`` divides by ``z + P2[2, 3]`` instead and gives the depth
``z + P2[2, 3]``; the infos hold those values, and
``center_projection='homogeneous'`` trains on them.
"""
import copy

import numpy as np
import pytest
import torch
from mmdet3d.registry import MODELS
from mmdet3d.structures import CameraInstance3DBoxes

from model_utils import config_train_dataset, converted_kitti_000007
from projects.MonoDGP.monodgp.datasets.transforms import MonoDGPRandomFlip3D
from projects.MonoDGP.monodgp.datasets.transforms.center_projection import \
    project_centers

#: P2 of frame 000007 (training/calib/000007.txt).
P2 = np.array([[721.5377, 0.0, 609.5593, 44.85728],
               [0.0, 721.5377, 172.854, 0.2163791],
               [0.0, 0.0, 1.0, 0.002745884]])
#: The first label_2 row of 000007: the only Car the official code keeps
#: (the two others are under 25 px tall, KITTI level 'UnKnown').
CAR = dict(box=(564.62, 174.59, 616.43, 224.74), h=1.61,
           loc=(-0.69, 1.69, 25.01))
IMG_W, IMG_H = 1242, 375
INPUT_W, INPUT_H = 1280, 384
#: float32 targets against float64 hand computation.
ATOL_PX = 1e-3


def official_centre(loc=CAR['loc'], h=CAR['h']):
    """(u, v) of the car's gravity centre, divided by z (official)."""
    x, y, z = loc
    return P2[:2] @ np.array([x, y - h / 2, z, 1.0]) / z


def homogeneous_centre(loc=CAR['loc'], h=CAR['h']):
    """(u, v) and depth of mmdet3d's points_cam2img."""
    x, y, z = loc
    uvw = P2 @ np.array([x, y - h / 2, z, 1.0])
    return uvw[:2] / uvw[2], uvw[2]


@pytest.fixture(scope='module')
def kitti_root(tmp_path_factory):
    return converted_kitti_000007(tmp_path_factory)


def build_dataset(root, **kwargs):
    """The config's train dataset on ``root``, augmentation off."""
    return config_train_dataset(root, augment=False, **kwargs)


def car_index(ann_info):
    """Position of the z = 25.01 car in ``ann_info``."""
    z = ann_info['gt_bboxes_3d'].tensor[:, 2].numpy()
    return int(np.argmin(np.abs(z - CAR['loc'][2])))


def test_hand_values_differ_by_the_issue_numbers():
    (u_off, v_off), ((u_h, v_h), w) = official_centre(), homogeneous_centre()
    # 0.067 input pixels (x 1280 / 1242) along u, u * P2[2, 3] / z
    assert (u_off - u_h) * INPUT_W / IMG_W == pytest.approx(0.067, abs=1e-3)
    assert u_off - u_h == pytest.approx(u_h * P2[2, 3] / 25.01, rel=1e-3)
    assert v_off - v_h == pytest.approx(v_h * P2[2, 3] / 25.01, rel=1e-3)
    assert w == pytest.approx(25.012746, abs=1e-6)


def test_project_centers_both_conventions():
    x, y, z = CAR['loc']
    centre = [[x, y - CAR['h'] / 2, z]]
    uv, depth = project_centers(centre, P2, 'camera_z')
    np.testing.assert_allclose(uv[0], official_centre(), atol=1e-9)
    assert depth[0] == z
    uv, depth = project_centers(centre, P2, 'homogeneous')
    np.testing.assert_allclose(uv[0], homogeneous_centre()[0], atol=1e-9)
    assert depth[0] == pytest.approx(homogeneous_centre()[1], abs=1e-12)
    with pytest.raises(ValueError, match='center_projection'):
        project_centers(centre, P2, 'w')


def test_dataset_targets_are_official_by_default(kitti_root):
    dataset, _ = build_dataset(kitti_root)
    ann = dataset.get_data_info(0)['ann_info']
    car = car_index(ann)
    np.testing.assert_allclose(ann['centers_2d'][car], official_centre(),
                               atol=ATOL_PX)
    assert ann['depths'][car] == np.float32(25.01)
    # every object: divided by its own z, depth target z
    gravity = ann['gt_bboxes_3d'].gravity_center.double().numpy()
    z = gravity[:, 2]
    expected = (gravity @ P2[:2, :3].T + P2[:2, 3]) / z[:, None]
    np.testing.assert_allclose(ann['centers_2d'], expected, atol=ATOL_PX)
    np.testing.assert_allclose(ann['depths'], z, rtol=1e-7)


def test_homogeneous_switch_gives_the_infos_values(kitti_root):
    dataset, _ = build_dataset(kitti_root, center_projection='homogeneous')
    info = dataset.get_data_info(0)
    ann = info['ann_info']
    car = car_index(ann)
    (u_h, v_h), w = homogeneous_centre()
    np.testing.assert_allclose(ann['centers_2d'][car], (u_h, v_h),
                               atol=ATOL_PX)
    assert ann['depths'][car] == pytest.approx(w, abs=1e-5)
    assert info['center_projection'] == 'homogeneous'
    rows = [row for row in info['instances'] if row['bbox_label'] >= 0]
    np.testing.assert_array_equal(
        ann['centers_2d'],
        np.array([row['center_2d'] for row in rows], np.float32))


def test_train_pipeline_box6d_and_depth_targets(kitti_root):
    """The packed sample's encoded targets, augmentation off."""
    dataset, cfg = build_dataset(kitti_root)
    sample = dataset[0]['data_samples']
    head = MODELS.build(dict(cfg.model.bbox_head, train_cfg=None))
    target, = head.get_targets([sample])
    assert len(target['labels']) == 1  # only the z = 25.01 car is kept
    # the test-time affine: uniform scale 1280 / 1242, centres aligned
    scale = INPUT_W / IMG_W
    offset = np.array([INPUT_W, INPUT_H]) / 2 - scale * np.array(
        [IMG_W, IMG_H]) / 2
    u, v = official_centre() * scale + offset
    corners = np.array(CAR['box']).reshape(2, 2) * scale + offset
    x1, y1, x2, y2 = corners.reshape(-1)
    expected = np.array([
        u / INPUT_W, v / INPUT_H, (u - x1) / INPUT_W, (x2 - u) / INPUT_W,
        (v - y1) / INPUT_H, (y2 - v) / INPUT_H
    ])
    np.testing.assert_allclose(target['box6d'][0].numpy(), expected,
                               atol=ATOL_PX / INPUT_W)
    assert target['depth'][0].item() == pytest.approx(25.01, abs=1e-6)


def test_flipped_box_projects_onto_the_flipped_official_centre(kitti_root):
    dataset, _ = build_dataset(kitti_root)
    results = copy.deepcopy(dataset.get_data_info(0))
    results.update(box_type_3d=dataset.box_type_3d,
                   box_mode_3d=dataset.box_mode_3d)
    results = dataset.pipeline.transforms[0](results)  # load image
    for step in dataset.pipeline.transforms[1:3]:  # annotations, fields
        results = step(results)
    boxes = results['gt_bboxes_3d']
    centres = results['centers_2d'].copy()
    out = MonoDGPRandomFlip3D(flip_ratio_bev_horizontal=1.0)(results)
    np.testing.assert_allclose(out['centers_2d'][:, 0],
                               IMG_W - centres[:, 0], atol=ATOL_PX)
    assert isinstance(out['gt_bboxes_3d'], CameraInstance3DBoxes)
    proj, _ = project_centers(out['gt_bboxes_3d'].gravity_center.numpy(),
                              P2, 'camera_z')
    np.testing.assert_allclose(proj, out['centers_2d'], atol=ATOL_PX)
    torch.testing.assert_close(out['gt_bboxes_3d'].tensor[:, 1:6],
                               boxes.tensor[:, 1:6])
