# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""MonoDGPRandomFlip3D (``datasets/transforms/flip.py``): boxes, centres,
yaw and the kept calibration.

The objects, results and images are the in-memory fixtures of
``transform_utils``; the expected values are written from the official
MonoDGP rules, not taken from the code under test.
"""
import copy

import numpy as np
import pytest
from mmdet3d.structures import points_cam2img

from projects.MonoDGP.monodgp.datasets import (MonoDGPAlphaTarget,
                                               MonoDGPRandomFlip3D)
from projects.MonoDGP.monodgp.datasets.transforms.center_projection import \
    project_centers
from projects.MonoDGP.monodgp.datasets.transforms.flip import mirror_boxes_3d
from transform_utils import (ATOL_PX, ATOL_RAD, CU, FU, IMG_W, P2, make_object,
                             make_results, wrap)


def test_flip_boxes_centres_yaw_and_cam2img():
    objs = [
        make_object((580, 150, 660, 230), loc=(1.5, 1.6, 15.0), ry=0.4),
        make_object((100, 160, 300, 260), loc=(-9.0, 1.7, 14.0), ry=-2.9),
    ]
    results = make_results(objs)
    before = copy.deepcopy(results)
    out = MonoDGPRandomFlip3D(flip_ratio_bev_horizontal=1.0)(results)
    assert out['flip'] is True
    np.testing.assert_allclose(out['cam2img'], P2)  # NOT w - cx
    old_box = before['gt_bboxes']
    np.testing.assert_allclose(
        out['gt_bboxes'],
        np.stack([
            IMG_W - old_box[:, 2], old_box[:, 1], IMG_W - old_box[:, 0],
            old_box[:, 3]
        ], 1))
    np.testing.assert_allclose(
        out['centers_2d'][:, 0],
        IMG_W - before['centers_2d'][:, 0],
        atol=ATOL_PX)
    np.testing.assert_allclose(out['centers_2d'][:, 1],
                               before['centers_2d'][:, 1])
    yaw = out['gt_bboxes_3d'].tensor[:, 6].numpy()
    np.testing.assert_allclose(
        yaw,
        wrap(np.pi - before['gt_bboxes_3d'].tensor[:, 6].numpy()),
        atol=ATOL_RAD)
    assert np.all(np.abs(yaw) <= np.pi)
    # the mirrored 3D box projects (original P2) onto the flipped centre
    proj = points_cam2img(out['gt_bboxes_3d'].gravity_center.numpy(), P2)
    np.testing.assert_allclose(proj, out['centers_2d'], atol=1e-2)
    # y, z and the sizes are kept
    np.testing.assert_allclose(out['gt_bboxes_3d'].tensor[:, 1:6],
                               before['gt_bboxes_3d'].tensor[:, 1:6])
    # alpha target: official formula, flipped yaw and box, original calib
    alphas = MonoDGPAlphaTarget()(out)['alphas']
    u_c = (out['gt_bboxes'][:, 0] + out['gt_bboxes'][:, 2]) / 2
    np.testing.assert_allclose(
        alphas, wrap(yaw - np.arctan2(u_c - CU, FU)), atol=ATOL_RAD)


def test_flip_mirrors_boxes_in_the_centres_convention():
    """With ``center_projection='camera_z'`` (official centres, divided by
    z) the mirrored box projects onto the flipped centre in that
    convention; mirrored as for mmdet3d's ``w`` it would be
    ``W * P2[2, 3] / z`` px off (0.24 px at 14 m)."""
    objs = [
        make_object((580, 150, 660, 230), loc=(1.5, 1.6, 15.0), ry=0.4),
        make_object((100, 160, 300, 260), loc=(-9.0, 1.7, 14.0), ry=-2.9),
    ]
    results = make_results(objs)
    gravity = results['gt_bboxes_3d'].gravity_center.numpy()
    centres, depths = project_centers(gravity, P2, 'camera_z')
    results.update(centers_2d=centres.astype(np.float32),
                   depths=depths.astype(np.float32),
                   center_projection='camera_z')
    out = MonoDGPRandomFlip3D(flip_ratio_bev_horizontal=1.0)(
        copy.deepcopy(results))
    np.testing.assert_allclose(out['centers_2d'][:, 0],
                               IMG_W - centres[:, 0], atol=1e-3)
    proj, _ = project_centers(out['gt_bboxes_3d'].gravity_center.numpy(),
                              P2, 'camera_z')
    np.testing.assert_allclose(proj, out['centers_2d'], atol=1e-3)
    mirrored_w = mirror_boxes_3d(results['gt_bboxes_3d'], P2, IMG_W)
    proj_w, _ = project_centers(mirrored_w.gravity_center.numpy(), P2,
                                'camera_z')
    assert np.abs(proj_w - out['centers_2d']).max() > 0.2


def test_flip_alpha_is_pi_minus_alpha_for_a_centred_camera():
    # alpha' = pi - ry - atan2(W - u - cu, fu) equals pi - alpha exactly iff
    # cu = W / 2 (the flip mirrors about W / 2, the calib is kept)
    centred = P2.copy()
    centred[0, 2] = IMG_W / 2
    objs = [
        make_object((580, 150, 660, 230), ry=0.4),
        make_object((100, 160, 300, 260), ry=-2.9),
        make_object((1000, 160, 1200, 260), ry=3.0),
    ]
    results = make_results(objs, cam2img=centred)
    alpha = MonoDGPAlphaTarget()(copy.deepcopy(results))['alphas']
    flipped = MonoDGPRandomFlip3D(flip_ratio_bev_horizontal=1.0)(results)
    alpha_flip = MonoDGPAlphaTarget()(flipped)['alphas']
    np.testing.assert_allclose(alpha_flip, wrap(np.pi - alpha), atol=ATOL_RAD)
    # with KITTI's cu the object at cu is off by atan2(W - 2 cu, fu)
    results = make_results([make_object((CU - 40, 150, CU + 40, 230))])
    alpha = MonoDGPAlphaTarget()(copy.deepcopy(results))['alphas']
    flipped = MonoDGPRandomFlip3D(flip_ratio_bev_horizontal=1.0)(results)
    alpha_flip = MonoDGPAlphaTarget()(flipped)['alphas']
    assert alpha_flip[0] == pytest.approx(
        float(wrap(np.pi - alpha[0] - np.arctan2(IMG_W - 2 * CU, FU))),
        abs=ATOL_RAD)
