# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""The Waymo matcher (``evaluation/waymo_hungarian.py``): the official op's
tie order, and an optimal assignment."""
import numpy as np
from scipy.optimize import linear_sum_assignment

from projects.MonoDGP.monodgp.evaluation.waymo_hungarian import (
    assign_predictions, kuhn_munkres)

__all__ = []


def test_matcher_prefers_the_first_of_equal_weights():
    """Ties: the earlier row keeps its column; columns by index."""
    rows, cols = assign_predictions(np.array([[5, 0], [5, 0]]))
    assert rows.tolist() == [0] and cols.tolist() == [0]
    rows, cols = assign_predictions(np.array([[5, 5]]))
    assert rows.tolist() == [0] and cols.tolist() == [0]
    rows, cols = assign_predictions(np.array([[3, 0], [5, 0], [5, 0]]))
    assert rows.tolist() == [1] and cols.tolist() == [0]


def test_kuhn_munkres_is_optimal():
    """Same total weight as scipy on random matrices with many ties."""
    rng = np.random.default_rng(0)
    for _ in range(300):
        size = int(rng.integers(1, 8))
        weight = rng.integers(0, 4, (size, size)) * (rng.random(
            (size, size)) < 0.5)
        perm = kuhn_munkres(weight)
        assert sorted(perm.tolist()) == list(range(size))
        rows, cols = linear_sum_assignment(weight, maximize=True)
        assert weight[np.arange(size), perm].sum() == weight[rows,
                                                             cols].sum()
