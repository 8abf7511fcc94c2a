# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""MonoDGPAffineResize (``datasets/transforms/affine_resize.py``): the
test-time and random-crop affines, the official float32 points and the boxes
following the image.

The objects, results and images are the in-memory fixtures of
``transform_utils``; the expected values are written from the official
MonoDGP rules, not taken from the code under test.
"""
import cv2
import numpy as np
import pytest

from projects.MonoDGP.monodgp.datasets import MonoDGPAffineResize
from projects.MonoDGP.monodgp.datasets.transforms.affine_resize import (
    affine_matrix, float32_point_affine, warp_image)
from transform_utils import (ATOL_PX, IMG_H, IMG_W, INPUT_H, INPUT_W, P2,
                             make_object, make_results, random_image)

TEST_SCALE = INPUT_W / IMG_W


def test_affine_test_time_maps_corners_and_scale():
    results = make_results([make_object((100, 150, 200, 250))])
    out = MonoDGPAffineResize(random_crop=0.0)(results)
    mat = out['trans_mat']
    assert mat.shape == (3, 3) and mat.dtype == np.float32
    assert out['crop_scale'] == 1.0
    assert np.isclose(mat[0, 0], TEST_SCALE) and np.isclose(
        mat[1, 1], TEST_SCALE)
    # no rotation (the official map, solved from float32 points, has
    # round-off there)
    assert abs(mat[0, 1]) < 1e-12 and abs(mat[1, 0]) < 1e-12
    corners = np.array([[0, 0, 1], [IMG_W, 0, 1], [0, IMG_H, 1],
                        [IMG_W, IMG_H, 1], [IMG_W / 2, IMG_H / 2, 1]])
    half_h = TEST_SCALE * IMG_H / 2
    expected = np.array([[0, INPUT_H / 2 - half_h],
                         [INPUT_W, INPUT_H / 2 - half_h],
                         [0, INPUT_H / 2 + half_h],
                         [INPUT_W, INPUT_H / 2 + half_h],
                         [INPUT_W / 2, INPUT_H / 2]])
    np.testing.assert_allclose(
        (corners @ mat.T.astype(np.float64))[:, :2], expected, atol=ATOL_PX)
    assert out['img'].shape == (INPUT_H, INPUT_W, 3)
    assert out['img_shape'] == (INPUT_H, INPUT_W)
    assert out['ori_shape'] == (IMG_H, IMG_W)
    np.testing.assert_allclose(out['ori_cam2img'], P2)  # the original
    # cam2img becomes the projection of the warped image
    np.testing.assert_allclose(out['cam2img'],
                               np.vstack([mat @ np.asarray(P2)[:3], P2[3]]))
    # a known box: (100, 150) -> (k * 100, 192 + k * (150 - 187.5))
    np.testing.assert_allclose(
        out['gt_bboxes'][0], [
            TEST_SCALE * 100, INPUT_H / 2 + TEST_SCALE * (150 - IMG_H / 2),
            TEST_SCALE * 200, INPUT_H / 2 + TEST_SCALE * (250 - IMG_H / 2)
        ],
        atol=ATOL_PX)


def test_affine_random_crop_follows_official_draws_and_scales_depth():
    results = make_results([make_object((500, 150, 600, 250))])
    depth = results['depths'].copy()
    centre_in = results['centers_2d'].copy()
    np.random.seed(3)
    out = MonoDGPAffineResize(random_crop=1.0, scale=0.05, shift=0.05)(results)
    # redo the official draws with the same state
    np.random.seed(3)
    np.random.random()
    crop_scale = np.clip(np.random.randn() * 0.05 + 1, 0.95, 1.05)
    cx = IMG_W / 2 + IMG_W * np.clip(np.random.randn() * 0.05, -0.1, 0.1)
    cy = IMG_H / 2 + IMG_H * np.clip(np.random.randn() * 0.05, -0.1, 0.1)
    k = INPUT_W / (IMG_W * crop_scale)
    assert out['crop_scale'] == pytest.approx(crop_scale)
    assert out['affine_aug'] is True
    np.testing.assert_allclose(
        out['trans_mat'], [[k, 0, INPUT_W / 2 - k * cx],
                           [0, k, INPUT_H / 2 - k * cy], [0, 0, 1]],
        rtol=1e-6,
        atol=1e-4)
    np.testing.assert_allclose(out['depths'], depth * crop_scale, rtol=1e-6)
    np.testing.assert_allclose(
        out['centers_2d'],
        (centre_in - [cx, cy]) * k + [INPUT_W / 2, INPUT_H / 2],
        atol=ATOL_PX)


def test_affine_float32_points_as_the_official_map():
    """The official map and inverse (float32 point pairs through
    cv2.getAffineTransform) are within 1e-5 of the exact ones, and the
    default warps with them; ``float32_points=False`` uses the exact map."""
    center, crop_w = np.array([565.11, 195.0]), IMG_W * 1.035
    exact = affine_matrix(center, crop_w, (INPUT_W, INPUT_H))
    mat, inv = float32_point_affine(center, crop_w, (INPUT_W, INPUT_H))
    assert 0 < np.abs(mat - exact).max() < 1e-5
    assert 0 < np.abs(inv - np.linalg.inv(exact)).max() < 1e-5
    np.testing.assert_array_equal(mat[2], [0, 0, 1])
    img = random_image(0)
    outs = {}
    for float32_points, kwargs in ((True, {}),
                                   (False, dict(float32_points=False))):
        results = make_results([make_object((100, 150, 200, 250))], img=img)
        np.random.seed(3)
        outs[float32_points] = MonoDGPAffineResize(
            random_crop=1.0, **kwargs)(results)
    np.random.seed(3)  # the draws of the official crop
    np.random.random()
    crop_scale = np.clip(np.random.randn() * 0.05 + 1, 0.95, 1.05)
    center = np.array([IMG_W, IMG_H]) / 2
    for axis, size in enumerate((IMG_W, IMG_H)):
        center[axis] += size * np.clip(np.random.randn() * 0.05, -0.1, 0.1)
    mat, inv = float32_point_affine(center, IMG_W * crop_scale,
                                    (INPUT_W, INPUT_H))
    official = warp_image(img, mat, (INPUT_W, INPUT_H), 'pillow', inv)
    np.testing.assert_array_equal(outs[True]['img'], official)
    exact = affine_matrix(center, IMG_W * crop_scale, (INPUT_W, INPUT_H))
    np.testing.assert_array_equal(outs[False]['img'],
                                  warp_image(img, exact, (INPUT_W, INPUT_H),
                                             'pillow'))
    # one level apart at a few values
    diff = np.abs(official.astype(int) - outs[False]['img'])
    assert diff.max() == 1 and 0 < (diff > 0).mean() < 1e-3


def test_affine_boxes_follow_the_image():
    """A painted rectangle ends up at the transformed 2D box."""
    img = np.zeros((IMG_H, IMG_W, 3), np.uint8)
    x1, y1, x2, y2 = 400, 120, 560, 260
    img[y1:y2, x1:x2] = 255  # pixels x1 .. x2-1: edges at x1 - .5, x2 - .5
    results = make_results([make_object((x1, y1, x2, y2))], img=img)
    np.random.seed(7)
    out = MonoDGPAffineResize(random_crop=1.0)(results)
    assert out['crop_scale'] != 1.0
    ys, xs = np.nonzero(out['img'][:, :, 0] >= 128)
    # pixel-centre convention: pixel i covers [i - .5, i + .5]
    mat = out['trans_mat'].astype(np.float64)
    edges = np.array([[x1 - .5, y1 - .5, 1], [x2 - .5, y2 - .5, 1]]) @ mat.T
    assert abs(xs.min() - edges[0, 0]) <= 1 and abs(xs.max() -
                                                    edges[1, 0]) <= 1
    assert abs(ys.min() - edges[0, 1]) <= 1 and abs(ys.max() -
                                                    edges[1, 1]) <= 1
    box = out['gt_bboxes'][0]
    np.testing.assert_allclose(
        box, [
            *(np.array([x1, y1, 1]) @ mat.T)[:2],
            *(np.array([x2, y2, 1]) @ mat.T)[:2]
        ],
        atol=ATOL_PX)


def test_affine_cv2_backend_close_to_pillow():
    img = cv2.GaussianBlur(random_image(0), (9, 9), 3)
    results = make_results([], img=img)
    mat = MonoDGPAffineResize(random_crop=0.0)(results)['trans_mat']
    pil = warp_image(img, mat.astype(np.float64), (INPUT_W, INPUT_H),
                     'pillow').astype(int)
    ocv = warp_image(img, mat.astype(np.float64), (INPUT_W, INPUT_H),
                     'cv2').astype(int)
    assert np.abs(pil - ocv)[4:-4, 4:-4].max() <= 1
