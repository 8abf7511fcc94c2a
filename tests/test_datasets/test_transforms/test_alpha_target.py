# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""MonoDGPAlphaTarget (``datasets/transforms/alpha_target.py``): the
official alpha formula and its range.

The objects, results and images are the in-memory fixtures of
``transform_utils``; the expected values are written from the official
MonoDGP rules, not taken from the code under test.
"""
import numpy as np
import pytest

from projects.MonoDGP.monodgp.datasets import MonoDGPAlphaTarget
from transform_utils import ATOL_RAD, CU, FU, make_object, make_results, wrap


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
