# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""PackMonoDGPInputs (``datasets/transforms/pack.py``): every key and meta
the model reads.

The objects, results and images are the in-memory fixtures of
``transform_utils``; the expected values are written from the official
MonoDGP rules, not taken from the code under test.
"""
import numpy as np
import torch
from mmdet3d.structures import CameraInstance3DBoxes, Det3DDataSample

from projects.MonoDGP.monodgp.datasets import (MonoDGPAffineResize,
                                               MonoDGPAlphaTarget,
                                               MonoDGPRandomFlip3D,
                                               MonoDGPRegionMask,
                                               PackMonoDGPInputs)
from transform_utils import (IMG_H, IMG_W, INPUT_H, INPUT_W, P2, make_object,
                             make_results, random_image)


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
