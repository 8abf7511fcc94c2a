# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Mixup3D (``datasets/transforms/mixup3d.py``): the partner draw, the label
union and the PIL blend.

The objects, results and images are the in-memory fixtures of
``transform_utils``; the expected values are written from the official
MonoDGP rules, not taken from the code under test.
"""
import copy

import numpy as np
import torch
from mmdet3d.structures import points_cam2img
from PIL import Image

from projects.MonoDGP.monodgp.datasets import (Mixup3D, MonoDGPLabelFilter,
                                               MonoDGPRandomFlip3D)
from projects.MonoDGP.monodgp.datasets.transforms.mixup3d import blend_images
from transform_utils import (P2, FakeDataset, make_object, make_results,
                             random_image)


def identity(results):
    """Partner 'loading' for infos that already hold the arrays."""
    return results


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
