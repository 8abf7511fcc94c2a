# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""MonoDGPLabelFilter and MonoDGPCenterFilter
(``datasets/transforms/object_filter.py``): the official rules at their
boundaries.

The objects, results and images are the in-memory fixtures of
``transform_utils``; the expected values are written from the official
MonoDGP rules, not taken from the code under test.
"""
import copy

import numpy as np

from projects.MonoDGP.monodgp.datasets import (MonoDGPCenterFilter,
                                               MonoDGPLabelFilter)
from transform_utils import input_space_results, make_object, make_results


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


def test_label_filter_keep_labels_is_the_official_writelist():
    objs = [make_object((0, 100, 50, 200), label=lbl) for lbl in (0, 1, 2)]
    kept = MonoDGPLabelFilter(keep_labels=[2])(make_results(objs))
    np.testing.assert_array_equal(kept['gt_labels_3d'], [2])
    kept = MonoDGPLabelFilter()(make_results(objs))
    np.testing.assert_array_equal(kept['gt_labels_3d'], [0, 1, 2])
