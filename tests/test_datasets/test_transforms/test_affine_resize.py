# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Tests of the MonoDGP data transforms (``monodgp/datasets/transforms``).

The fixtures are in memory: a KITTI P2, hand-placed objects (label boxes
chosen at the rule boundaries), small synthetic images and a stand-in
dataset for Mixup3D (``get_data_info`` / ``__len__`` / box types, which is
all Mixup3D reads). The expected values are written from the official
MonoDGP rules (spec ``official_implementation.md`` §1.4, §2.5), not taken
from the code under test.
"""
import copy
import os.path as osp

import cv2
import numpy as np
import pytest
import torch
from mmcv.transforms import Compose
from mmdet3d.registry import TRANSFORMS
from mmdet3d.structures import (Box3DMode, CameraInstance3DBoxes,
                                Det3DDataSample, points_cam2img)
from mmengine.config import Config
from mmengine.registry import init_default_scope
from PIL import Image

from model_utils import REPO
from projects.MonoDGP.monodgp.datasets import (
    ImageLoadError, Mixup3D, MonoDGPAffineResize, MonoDGPAlphaTarget,
    MonoDGPCenterFilter, MonoDGPLabelFilter, MonoDGPLoadImageFromFile,
    MonoDGPPhotoMetricDistortion, MonoDGPRandomFlip3D, MonoDGPRegionMask,
    PackMonoDGPInputs)
from projects.MonoDGP.monodgp.datasets.transforms.affine_resize import (
    affine_matrix, float32_point_affine, warp_image)
from projects.MonoDGP.monodgp.datasets.transforms.center_projection import \
    project_centers
from projects.MonoDGP.monodgp.datasets.transforms.flip import mirror_boxes_3d
from projects.MonoDGP.monodgp.datasets.transforms.mixup3d import blend_images
from projects.MonoDGP.monodgp.datasets.transforms.region_mask import \
    paint_region_mask

DATA_CFG = osp.join(REPO, 'projects', 'MonoDGP', 'configs', '_base_',
                    'datasets', 'kitti-mono3d-monodgp.py')
# KITTI P2 of sequence 2011_09_26 (frame 000000 of the training set).
P2 = np.array([[721.5377, 0.0, 609.5593, 44.85728],
               [0.0, 721.5377, 172.854, 0.2163791],
               [0.0, 0.0, 1.0, 0.002745884], [0.0, 0.0, 0.0, 1.0]])
FU, CU = P2[0, 0], P2[0, 2]
IMG_W, IMG_H = 1242, 375
INPUT_W, INPUT_H = 1280, 384
TEST_SCALE = INPUT_W / IMG_W
ATOL_PX = 1e-3
ATOL_RAD = 1e-5


def wrap(angle):
    """Wrap once into [-pi, pi] (official rule)."""
    angle = np.asarray(angle, np.float64)
    angle = np.where(angle > np.pi, angle - 2 * np.pi, angle)
    return np.where(angle < -np.pi, angle + 2 * np.pi, angle)


def make_object(box,
                loc=(1.0, 1.6, 20.0),
                dims=(4.0, 1.5, 1.6),
                ry=0.3,
                label=2,
                truncated=0.0,
                occluded=0):
    """One object: label box (xyxy), bottom-centre loc, (l, h, w), ry."""
    return dict(
        box=tuple(box),
        loc=tuple(loc),
        dims=tuple(dims),
        ry=ry,
        label=label,
        truncated=truncated,
        occluded=occluded)


def make_results(objects, img=None, cam2img=P2, size=(IMG_H, IMG_W)):
    """Pipeline results as the loading transforms leave them."""
    height, width = size
    if img is None:
        img = np.zeros((height, width, 3), np.uint8)
    rows = [o['loc'] + o['dims'] + (o['ry'], ) for o in objects]
    boxes_3d = CameraInstance3DBoxes(np.array(rows, np.float32).reshape(-1, 7))
    uvd = points_cam2img(
        boxes_3d.gravity_center.numpy(), cam2img,
        with_depth=True).reshape(-1, 3)
    labels = np.array([o['label'] for o in objects], np.int64)
    return dict(
        img=img,
        img_shape=img.shape[:2],
        ori_shape=img.shape[:2],
        cam2img=np.asarray(cam2img).tolist(),
        images=dict(
            CAM2=dict(
                cam2img=np.asarray(cam2img).tolist(),
                height=height,
                width=width,
                img_path='fake.png')),
        instances=[dict() for _ in objects],
        sample_idx=0,
        lidar2cam=np.eye(4),
        img_path='fake.png',
        box_type_3d=CameraInstance3DBoxes,
        box_mode_3d=Box3DMode.CAM,
        gt_bboxes=np.array([o['box'] for o in objects],
                           np.float32).reshape(-1, 4),
        gt_bboxes_labels=labels.copy(),
        gt_bboxes_3d=boxes_3d,
        gt_labels_3d=labels,
        centers_2d=uvd[:, :2].astype(np.float32),
        depths=uvd[:, 2].astype(np.float32),
        truncated=np.array([o['truncated'] for o in objects], np.float32),
        occluded=np.array([o['occluded'] for o in objects], np.int64))


class FakeDataset:
    """What Mixup3D reads from a dataset: len, get_data_info, box types."""

    box_type_3d = CameraInstance3DBoxes
    box_mode_3d = Box3DMode.CAM

    def __init__(self, infos):
        self.infos = infos

    def __len__(self):
        return len(self.infos)

    def get_data_info(self, index):
        info = copy.deepcopy(self.infos[index])
        info['sample_idx'] = index
        return info


def identity(results):
    """Partner 'loading' for infos that already hold the arrays."""
    return results


def random_image(seed, size=(IMG_H, IMG_W)):
    """A uint8 noise image."""
    return np.random.default_rng(seed).integers(
        0, 256, size + (3, ), dtype=np.uint8)


# ----------------------------------------------------------------- affine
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


# ------------------------------------------------------------------- flip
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


def test_alpha_target_formula_and_range():
    objs = [
        make_object((CU - 20, 100, CU + 20, 200), ry=0.5),
        make_object((1000, 100, 1100, 200), ry=-3.1),
        make_object((0, 100, 60, 200), ry=3.1),
    ]
    out = MonoDGPAlphaTarget()(make_results(objs))
    assert out['alphas'].dtype == np.float32
    u_c = np.array([CU, 1050, 30])
    expected = wrap(np.array([0.5, -3.1, 3.1]) - np.arctan2(u_c - CU, FU))
    np.testing.assert_allclose(out['alphas'], expected, atol=ATOL_RAD)
    assert out['alphas'][0] == pytest.approx(0.5)  # centre at cu: alpha=ry
    assert np.all(np.abs(out['alphas']) <= np.pi)


# ---------------------------------------------------------- photometric
def test_photometric_brightness_casts_without_clipping(monkeypatch):
    # coins: brightness on, contrast-first mode off, every other step off
    coins = iter([1, 0, 0, 0, 0, 0])
    monkeypatch.setattr(np.random, 'randint', lambda n: next(coins))
    monkeypatch.setattr(np.random, 'uniform', lambda lo, hi: 10.0)
    img = np.zeros((4, 4, 3), np.uint8)
    img[..., 0], img[..., 1], img[..., 2] = 250, 100, 5
    out = MonoDGPPhotoMetricDistortion()(dict(img=img.copy()))['img']
    assert out.dtype == np.uint8 and out.shape == img.shape
    # +10, an HSV round trip (float error, truncated by the cast), then
    # the unclipped uint8 cast: 250 + 10 = 260 wraps (to 4 on x86-64)
    assert set(np.unique(out[..., 1])) <= {109, 110}
    assert set(np.unique(out[..., 2])) <= {14, 15}
    assert set(np.unique(out[..., 0])) <= {3, 4}
    coins = iter([1, 0, 0, 0, 0, 0])
    out_clip = MonoDGPPhotoMetricDistortion(clip=True)(
        dict(img=img.copy()))['img']
    assert np.all(out_clip[..., 0] == 255)


def test_photometric_permutation_acts_on_the_official_rgb_array(monkeypatch):
    # only the channel permutation fires, with order (1, 0, 2) of the RGB
    # array: official RGB -> (G, R, B); stored as BGR: (B, R, G)
    # draws: brightness, mode, saturation, hue, contrast, permute, order
    draws = iter([0, 0, 0, 0, 0, 1, 2])
    monkeypatch.setattr(np.random, 'randint', lambda n: next(draws))
    img = np.zeros((2, 2, 3), np.uint8)
    img[..., 0], img[..., 1], img[..., 2] = 10, 20, 30  # B, G, R
    out = MonoDGPPhotoMetricDistortion()(dict(img=img.copy()))['img']
    # (the HSV round trip may lose 1 to the truncating cast)
    np.testing.assert_allclose(out[0, 0], [10, 30, 20], atol=1)


def test_photometric_seeded_ranges():
    img = random_image(1, (32, 48))
    for seed in range(5):
        np.random.seed(seed)
        out = MonoDGPPhotoMetricDistortion()(dict(img=img.copy()))['img']
        assert out.dtype == np.uint8 and out.shape == img.shape


# ---------------------------------------------------------------- mixup
def partner_info(objects, img, cam2img=P2, num_rows=None):
    """An info that already holds loaded arrays (for ``identity``)."""
    info = make_results(objects, img=img, cam2img=cam2img)
    if num_rows is not None:
        info['instances'] = [dict() for _ in range(num_rows)]
    return info


def mixup(prob, infos, **kwargs):
    return Mixup3D(pre_transform=[identity], prob=prob, **kwargs), \
        FakeDataset(infos)


def test_mixup_prob_zero_is_identity():
    results = make_results([make_object((10, 10, 50, 60))],
                           img=random_image(0))
    transform, dataset = mixup(0.0, [partner_info([], random_image(1))])
    results['dataset'] = dataset
    results['flip'] = False
    expected = copy.deepcopy({
        k: v
        for k, v in results.items() if k != 'dataset'
    })
    for _ in range(10):
        out = transform(results)
    assert set(out) == set(expected) | {'dataset'}
    for key, value in expected.items():
        if isinstance(value, np.ndarray):
            np.testing.assert_array_equal(out[key], value)
    assert torch.equal(out['gt_bboxes_3d'].tensor,
                       expected['gt_bboxes_3d'].tensor)


def test_mixup_prob_one_unions_labels_and_blends():
    img_a, img_b = random_image(0), random_image(1)
    a_objs = [make_object((10, 10, 50, 60), label=0)]
    b_objs = [
        make_object((100, 100, 150, 160), label=1),
        make_object((300, 100, 350, 160), label=2, loc=(-2, 1.5, 70.0))
    ]
    results = make_results(a_objs, img=img_a)
    results['flip'] = False
    transform, dataset = mixup(1.0, [partner_info(b_objs, img_b)])
    results['dataset'] = dataset
    out = transform(results)
    np.testing.assert_array_equal(out['gt_labels_3d'], [0, 1, 2])
    np.testing.assert_array_equal(out['gt_bboxes_labels'], [0, 1, 2])
    np.testing.assert_array_equal(out['mix_partner'], [False, True, True])
    assert len(out['gt_bboxes_3d']) == 3 and out['gt_bboxes'].shape == (3, 4)
    assert out['centers_2d'].shape == (3, 2) and out['depths'].shape == (3, )
    pil = np.asarray(
        Image.blend(Image.fromarray(img_a), Image.fromarray(img_b), 0.5))
    np.testing.assert_array_equal(out['img'], pil)
    np.testing.assert_array_equal(out['img'],
                                  (img_a.astype(int) + img_b.astype(int)) // 2)
    assert out['mix_sample_idx'] == 0
    # the partner's far object skips the 65 m cut, A's would not
    kept = MonoDGPLabelFilter()(out)
    np.testing.assert_array_equal(kept['gt_labels_3d'], [0, 1, 2])


def test_blend_matches_pil_everywhere():
    a, b = random_image(2, (64, 64)), random_image(3, (64, 64))
    pil = np.asarray(Image.blend(Image.fromarray(a), Image.fromarray(b), .5))
    np.testing.assert_array_equal(blend_images(a, b), pil)


def test_mixup_never_picks_a_partner_with_other_calib_size_or_count():
    other_calib = P2.copy()
    other_calib[0, 2] += 1.0
    good = partner_info([make_object((100, 100, 150, 160), label=1)],
                        random_image(1))
    bad = [
        partner_info([make_object((1, 1, 9, 9), label=0)],
                     random_image(2),
                     cam2img=other_calib),
        partner_info([], random_image(3, (370, 1224))),
        partner_info([], random_image(4), num_rows=49),  # 1 + 49 >= 50
    ]
    transform, dataset = mixup(1.0, bad + [good])
    for seed in range(20):
        np.random.seed(seed)
        results = make_results([make_object((10, 10, 50, 60), label=0)],
                               img=random_image(0))
        results.update(flip=False, dataset=dataset)
        out = transform(results)
        if 'mix_partner' in out:
            assert out['mix_sample_idx'] == 3
            np.testing.assert_array_equal(out['gt_labels_3d'], [0, 1])


def test_mixup_falls_back_when_nothing_matches():
    other_calib = P2.copy()
    other_calib[1, 1] += 1.0
    transform, dataset = mixup(
        1.0, [partner_info([], random_image(1), cam2img=other_calib)])
    img = random_image(0)
    results = make_results([make_object((10, 10, 50, 60))], img=img)
    results.update(flip=False, dataset=dataset)
    out = transform(results)
    assert 'mix_partner' not in out
    np.testing.assert_array_equal(out['img'], img)
    assert len(out['gt_labels_3d']) == 1


def test_mixup_partner_flipped_once_like_the_sample():
    b_objs = [make_object((100, 100, 180, 160), loc=(-8, 1.6, 18.0))]
    img_b = random_image(1)
    transform, dataset = mixup(1.0, [partner_info(b_objs, img_b)])
    results = make_results([make_object((600, 100, 700, 200))],
                           img=random_image(0))
    results = MonoDGPRandomFlip3D(flip_ratio_bev_horizontal=1.0)(results)
    img_a = results['img'].copy()
    results['dataset'] = dataset
    out = transform(results)
    flipped_b = MonoDGPRandomFlip3D(flip_ratio_bev_horizontal=1.0)(
        partner_info(b_objs, img_b))
    np.testing.assert_allclose(out['centers_2d'][1],
                               flipped_b['centers_2d'][0])
    np.testing.assert_allclose(out['gt_bboxes'][1], flipped_b['gt_bboxes'][0])
    np.testing.assert_allclose(out['gt_bboxes_3d'].tensor[1],
                               flipped_b['gt_bboxes_3d'].tensor[0])
    np.testing.assert_array_equal(out['img'],
                                  blend_images(img_a, flipped_b['img']))
    np.testing.assert_array_equal(flipped_b['img'], img_b[:, ::-1])
    # one flip: the 3D centre still projects onto the flipped 2D centre
    proj = points_cam2img(out['gt_bboxes_3d'].gravity_center.numpy(), P2)
    np.testing.assert_allclose(proj, out['centers_2d'], atol=1e-2)


# -------------------------------------------------------------- filters
def test_label_filter_boundaries():
    objs = [
        make_object((0, 100, 50, 124)),  # 0 h = 24 + 1 = 25: keep
        make_object((0, 100, 50, 123.9)),  # 1 h < 25: drop
        make_object((0, 100, 50, 200), truncated=0.5),  # 2 keep
        make_object((0, 100, 50, 200), truncated=0.51),  # 3 drop
        make_object((0, 100, 50, 200), occluded=2),  # 4 keep
        make_object((0, 100, 50, 200), occluded=3),  # 5 drop
        make_object((0, 100, 50, 200), loc=(0, 1.6, 2.0)),  # 6 keep
        make_object((0, 100, 50, 200), loc=(0, 1.6, 1.99)),  # 7 drop
        make_object((0, 100, 50, 200), loc=(0, 1.6, 65.0)),  # 8 keep
        make_object((0, 100, 50, 200), loc=(0, 1.6, 65.01)),  # 9 drop
        make_object((0, 100, 50, 200), label=-1),  # 10 drop
    ]
    results = make_results(objs)
    results['instance_id'] = np.arange(len(objs))
    out = MonoDGPLabelFilter()(results)
    np.testing.assert_allclose(out['gt_bboxes_3d'].tensor[:, 2],
                               [20, 20, 20, 2.0, 65.0])
    np.testing.assert_allclose(out['gt_bboxes'][:, 3],
                               [124, 200, 200, 200, 200])
    np.testing.assert_allclose(out['truncated'], [0, .5, 0, 0, 0])
    np.testing.assert_array_equal(out['occluded'], [0, 0, 2, 0, 0])
    assert len(out['centers_2d']) == len(out['depths']) == 5


def test_label_filter_far_partner_switch():
    objs = [make_object((0, 100, 50, 200), loc=(0, 1.6, 70.0))] * 2
    results = make_results(objs)
    results['mix_partner'] = np.array([False, True])
    kept = MonoDGPLabelFilter()(copy.deepcopy(results))
    np.testing.assert_array_equal(kept['mix_partner'], [True])
    strict = MonoDGPLabelFilter(partner_max_depth=True)(results)
    assert len(strict['gt_labels_3d']) == 0


def input_space_results(boxes, centres):
    """Results after the affine (input pixels) for the centre filter."""
    results = make_results([make_object(b) for b in boxes])
    results['img_shape'] = (INPUT_H, INPUT_W)
    results['gt_bboxes'] = np.array(boxes, np.float32).reshape(-1, 4)
    results['centers_2d'] = np.array(centres, np.float32).reshape(-1, 2)
    return results


def test_centre_filter_boundaries():
    boxes = [(-10, 0, 10, 50), (-10, 0, 10, 50), (1270, 0, 1290, 50),
             (1270, 0, 1290, 50), (0, 370, 50, 400), (0, 370, 50, 400),
             (100, 100, 200, 200), (100, 100, 200, 200), (100, 100, 200, 200)]
    centres = [(0, 10), (-0.01, 10), (1279.99, 10), (1280, 10), (10, 383.99),
               (10, 384), (100, 150), (99.99, 150), (150, 200.01)]
    out = MonoDGPCenterFilter()(input_space_results(boxes, centres))
    np.testing.assert_allclose(
        out['centers_2d'], [(0, 10), (1279.99, 10), (10, 383.99), (100, 150)],
        atol=1e-4)


def test_centre_filter_caps_objects():
    boxes = [(100, 100, 200, 200)] * 7
    centres = [(150, 150)] * 3 + [(-1, 150)] + [(150, 150)] * 3
    out = MonoDGPCenterFilter(max_objs=4)(input_space_results(boxes, centres))
    assert len(out['gt_labels_3d']) == 4
    assert len(out['gt_bboxes_3d']) == 4


# ---------------------------------------------------------- region mask
def test_region_mask_equals_painted_boxes():
    boxes = [(10.7, 20.2, 30.9, 40.5), (1270.2, 380.5, 1300, 400),
             (-30, -5, -2, 50), (-0.5, 100, 3.5, 102.9)]
    results = input_space_results(boxes, [(0, 0)] * 4)
    mask = MonoDGPRegionMask()(copy.deepcopy(results))['gt_region_mask']
    expected = np.zeros((INPUT_H, INPUT_W), bool)
    expected[20:40, 10:30] = True
    expected[380:384, 1270:1280] = True
    expected[100:102, 0:3] = True
    clipped = expected.copy()  # box 2 lies left of the input: nothing
    # official: x2 = -2 is a negative slice end, columns [0, 1280 - 2)
    expected[0:50, 0:INPUT_W - 2] = True
    assert mask.dtype == bool and mask.shape == (INPUT_H, INPUT_W)
    np.testing.assert_array_equal(mask, expected)
    mask = MonoDGPRegionMask(clip_both_ends=True)(results)['gt_region_mask']
    np.testing.assert_array_equal(mask, clipped)


def test_region_mask_official_slices_of_boxes_off_the_input():
    """Python slices of the official ``int(max(x1, 0)):int(min(x2, W))``."""
    boxes = [(-30, -20, -0.5, -0.5),  # int(-0.5) = 0: empty slices
             (1300, 390, 1400, 400),  # starts past the far edges: nothing
             (-30, 300, 20, -1.5)]  # y2 = -1.5 -> rows [0, 384 - 1)
    mask = paint_region_mask(boxes, INPUT_H, INPUT_W)
    expected = np.zeros((INPUT_H, INPUT_W), bool)
    expected[300:INPUT_H - 1, 0:20] = True
    np.testing.assert_array_equal(mask, expected)
    assert not paint_region_mask(boxes, INPUT_H, INPUT_W, True).any()


def test_region_mask_painted_before_centre_filter():
    boxes = [(100, 100, 200, 200), (400, 100, 500, 200)]
    results = input_space_results(boxes, [(150, 150), (390, 150)])
    out = MonoDGPCenterFilter()(MonoDGPRegionMask()(results))
    assert len(out['gt_labels_3d']) == 1  # the second centre is off its box
    assert out['gt_region_mask'][150, 450]  # but it painted the mask


# ------------------------------------------------------------------ pack
def test_pack_carries_all_keys():
    objs = [
        make_object((500, 150, 600, 250)),
        make_object((700, 150, 760, 230), label=0)
    ]
    results = make_results(objs, img=random_image(0))
    results = MonoDGPRandomFlip3D(flip_ratio_bev_horizontal=1.0)(results)
    results = MonoDGPAlphaTarget()(results)
    results = MonoDGPAffineResize(random_crop=0.0)(results)
    results = MonoDGPRegionMask()(results)
    keys = [
        'img', 'gt_bboxes', 'gt_bboxes_labels', 'gt_bboxes_3d', 'gt_labels_3d',
        'centers_2d', 'depths', 'alphas', 'gt_region_mask'
    ]
    alphas = results['alphas'].copy()
    packed = PackMonoDGPInputs(keys=keys)(results)
    img = packed['inputs']['img']
    assert img.shape == (3, INPUT_H, INPUT_W) and img.dtype == torch.uint8
    sample = packed['data_samples']
    assert isinstance(sample, Det3DDataSample)
    gt3d, gt2d = sample.gt_instances_3d, sample.gt_instances
    assert isinstance(gt3d.bboxes_3d, CameraInstance3DBoxes)
    assert len(gt3d.bboxes_3d) == 2
    for name, shape, dtype in [('labels_3d', (2, ), torch.int64),
                               ('centers_2d', (2, 2), torch.float32),
                               ('depths', (2, ), torch.float32),
                               ('alphas', (2, ), torch.float32)]:
        assert gt3d[name].shape == shape and gt3d[name].dtype == dtype, name
    assert gt2d.bboxes.shape == (2, 4) and gt2d.bboxes.dtype == torch.float32
    assert gt2d.labels.tolist() == [2, 0]
    torch.testing.assert_close(gt3d.alphas, torch.from_numpy(alphas))
    mask = sample.gt_region_mask
    assert isinstance(mask, torch.Tensor) and mask.dtype == torch.bool
    assert mask.shape == (INPUT_H, INPUT_W) and mask.any()
    meta = sample.metainfo
    for key in ('trans_mat', 'crop_scale', 'ori_shape', 'img_shape', 'cam2img',
                'ori_cam2img', 'flip', 'sample_idx', 'img_path', 'box_type_3d',
                'lidar2cam'):
        assert key in meta, key
    assert meta['img_shape'] == (INPUT_H, INPUT_W)
    assert meta['ori_shape'] == (IMG_H, IMG_W)
    assert meta['crop_scale'] == 1.0 and meta['flip'] is True
    np.testing.assert_allclose(meta['ori_cam2img'], P2)
    np.testing.assert_allclose(
        np.asarray(meta['cam2img'])[:3],
        np.asarray(meta['trans_mat'], np.float64) @ np.asarray(P2)[:3],
        rtol=1e-6)
    moved = sample.to('cpu')
    assert moved.gt_region_mask.shape == (INPUT_H, INPUT_W)


# ------------------------------------------------- pipeline and loading
def train_pipeline_from_config():
    init_default_scope('mmdet3d')
    return Config.fromfile(DATA_CFG).train_pipeline


def write_png(path, img):
    assert cv2.imwrite(str(path), img)
    return str(path)


def empty_info(img_path):
    """A training info (after the dataset parsed it) without objects."""
    ann_info = dict(
        gt_bboxes=np.zeros((0, 4), np.float32),
        gt_bboxes_labels=np.zeros(0, np.int64),
        gt_bboxes_3d=CameraInstance3DBoxes(np.zeros((0, 7), np.float32)),
        gt_labels_3d=np.zeros(0, np.int64),
        centers_2d=np.zeros((0, 2), np.float32),
        depths=np.zeros(0, np.float32),
        truncated=np.zeros(0, np.float32),
        occluded=np.zeros(0, np.int64),
        instances=[])
    return dict(
        images=dict(
            CAM2=dict(
                img_path=img_path,
                cam2img=P2.tolist(),
                height=IMG_H,
                width=IMG_W)),
        img_path=img_path,
        cam2img=P2,
        lidar2cam=np.eye(4),
        sample_idx=0,
        instances=[],
        ann_info=ann_info,
        box_type_3d=CameraInstance3DBoxes,
        box_mode_3d=Box3DMode.CAM)


def test_config_train_pipeline_on_an_empty_frame(tmp_path):
    path = write_png(tmp_path / '000000.png', random_image(0))
    pipeline = Compose(train_pipeline_from_config())
    dataset = FakeDataset([empty_info(path)])
    for seed in range(4):  # covers flip / mixup / crop on and off
        np.random.seed(seed)
        info = empty_info(path)
        info['dataset'] = dataset
        packed = pipeline(info)
        sample = packed['data_samples']
        assert packed['inputs']['img'].shape == (3, INPUT_H, INPUT_W)
        gt3d = sample.gt_instances_3d
        assert gt3d.bboxes_3d.tensor.shape == (0, 7)
        assert gt3d.labels_3d.shape == (0, )
        assert gt3d.centers_2d.shape == (0, 2)
        assert gt3d.depths.shape == (0, ) and gt3d.alphas.shape == (0, )
        assert sample.gt_instances.bboxes.shape == (0, 4)
        assert sample.gt_instances.labels.shape == (0, )
        assert sample.gt_region_mask.shape == (INPUT_H, INPUT_W)
        assert not sample.gt_region_mask.any()


def test_config_pipelines_build():
    cfg = Config.fromfile(DATA_CFG)
    init_default_scope('mmdet3d')
    for pipeline in (cfg.train_pipeline, cfg.test_pipeline):
        for step in pipeline:
            TRANSFORMS.build(step)
    assert cfg.train_dataloader.dataset.type == 'MonoDGPKittiDataset'
    assert cfg.val_evaluator.ann_file == 'data/kitti/kitti_infos_val.pkl'


def test_missing_image_names_file_and_sample(tmp_path):
    info = empty_info(str(tmp_path / 'nope' / '000123.png'))
    info['sample_idx'] = 42
    with pytest.raises(ImageLoadError, match=r'000123\.png.*sample 42'):
        MonoDGPLoadImageFromFile()(info)


def test_corrupt_image_names_file_and_sample(tmp_path):
    path = tmp_path / '000007.png'
    path.write_bytes(b'this is not a png')
    info = empty_info(str(path))
    info['sample_idx'] = 3
    with pytest.raises(ImageLoadError, match=r'000007\.png.*sample 3'):
        MonoDGPLoadImageFromFile()(info)


def test_loaded_image_is_bgr_with_shapes(tmp_path):
    img = random_image(5, (20, 30))
    info = empty_info(write_png(tmp_path / 'a.png', img))
    out = MonoDGPLoadImageFromFile()(info)
    np.testing.assert_array_equal(out['img'], img)
    assert out['img_shape'] == (20, 30) and out['ori_shape'] == (20, 30)


def test_label_filter_keep_labels_is_the_official_writelist():
    objs = [make_object((0, 100, 50, 200), label=lbl) for lbl in (0, 1, 2)]
    kept = MonoDGPLabelFilter(keep_labels=[2])(make_results(objs))
    np.testing.assert_array_equal(kept['gt_labels_3d'], [2])
    kept = MonoDGPLabelFilter()(make_results(objs))
    np.testing.assert_array_equal(kept['gt_labels_3d'], [0, 1, 2])
