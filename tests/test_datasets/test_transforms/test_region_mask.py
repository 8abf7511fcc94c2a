# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""MonoDGPRegionMask (``datasets/transforms/region_mask.py``): the painted
boxes, the official slices of boxes off the input.

The objects, results and images are the in-memory fixtures of
``transform_utils``; the expected values are written from the official
MonoDGP rules, not taken from the code under test.
"""
import copy

import numpy as np

from projects.MonoDGP.monodgp.datasets import (MonoDGPCenterFilter,
                                               MonoDGPRegionMask)
from projects.MonoDGP.monodgp.datasets.transforms.region_mask import \
    paint_region_mask
from transform_utils import INPUT_H, INPUT_W, input_space_results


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
