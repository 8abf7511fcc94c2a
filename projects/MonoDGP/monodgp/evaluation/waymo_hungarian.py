# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""The official Waymo matcher's assignment: quantised weights, Kuhn-Munkres.

The official ``HungarianMatcher`` (``matcher.cc``) stores each IoU as a
float32, keeps the pairs with ``iou >= threshold`` (float32 compare) and
gives them the integer weight ``round(iou * 1e6)`` (a float32 product,
rounded half away from zero); every other pair weighs 0. It then solves
the square maximum-weight assignment with the vertex-labelling
Kuhn-Munkres method of ``hungarian.cc`` (rows: the predictions above the
score cutoff in input order; columns: the ground truths) and drops the
assigned pairs that cannot match.

Where several assignments reach the maximum weight (equal IoUs after the
rounding, e.g. a duplicate box), which one the official matcher returns
depends on the steps of that method, not only on the weights. This module
follows the same steps (rows taken in order; the equality subgraph
scanned by increasing column; the first unvisited tight column taken;
labels improved by the smallest slack over the tree) so that it returns
the same assignment, ties included. :func:`quantized_iou_weights` gives
the weights.
"""
from typing import Tuple

import numpy as np

__all__ = ['kuhn_munkres', 'quantized_iou_weights', 'can_match',
           'MAX_IOU_WEIGHT']

#: ``kMaxIoU``: the weight of IoU 1.
MAX_IOU_WEIGHT = 1000 * 1000


def can_match(iou: np.ndarray, threshold: float) -> np.ndarray:
    """Whether pairs may match: float32 IoU ``>=`` float32 threshold.

    Args:
        iou (np.ndarray): IoUs (any shape), float32 or float64.
        threshold (float | np.ndarray): IoU threshold(s), broadcastable.

    Returns:
        np.ndarray: bool, shape of ``iou``.
    """
    return np.asarray(iou, np.float32) >= np.asarray(threshold, np.float32)


def quantized_iou_weights(iou: np.ndarray) -> np.ndarray:
    """The official matching weight ``round(float32(iou) * 1e6)``.

    The product is a float32 (as ``float * int`` in C++); the rounding is
    half away from zero (``std::round``), exact in float64 for these
    non-negative values.

    Args:
        iou (np.ndarray): IoUs in [0, 1] (any shape).

    Returns:
        np.ndarray: int64 weights in [0, ``MAX_IOU_WEIGHT``].
    """
    product = np.asarray(iou, np.float32) * np.float32(MAX_IOU_WEIGHT)
    return np.floor(product.astype(np.float64) + 0.5).astype(np.int64)


def _tight_columns(row: int, weight: np.ndarray, lx: np.ndarray,
                   ly: np.ndarray) -> np.ndarray:
    """Columns of the equality subgraph at ``row``, by increasing index."""
    return np.flatnonzero(lx[row] + ly == weight[row])


def _grow(columns: np.ndarray, parent: int, order: list, parents: list,
          seen: np.ndarray) -> None:
    """Append the unseen ``columns`` to the reachable set, with a parent."""
    for col in columns[~seen[columns]]:
        seen[col] = True
        order.append(int(col))
        parents.append(parent)


def _augment(tree_rows: list, tree_cols: list, col_parents: list,
             row_match: np.ndarray, col_match: np.ndarray) -> None:
    """Flip the alternating path from the last tree column to the root."""
    col = tree_cols[-1]
    for k in range(len(tree_cols) - 1, -1, -1):
        if tree_cols[k] != col:
            continue
        pos = col_parents[k]
        row = tree_rows[pos]
        col_next = row_match[row]
        row_match[row], col_match[col] = col, row
        col = col_next
        if pos == 0:
            return
    raise AssertionError('no augmenting path to the tree root')


def kuhn_munkres(weight: np.ndarray) -> np.ndarray:
    """Maximum-weight perfect assignment of a square integer matrix.

    The vertex-labelling method with the official matcher's order of
    steps, hence its choice among equal-weight assignments (module doc).

    Args:
        weight (np.ndarray): (n, n) non-negative integer weights.

    Returns:
        np.ndarray: (n, ) int64, the column assigned to each row.
    """
    weight = np.asarray(weight, np.int64)
    size = len(weight)
    lx, ly = weight.max(axis=1), np.zeros(size, np.int64)
    row_match = np.full(size, -1, np.int64)
    col_match = np.full(size, -1, np.int64)
    for root in range(size):
        if row_match[root] >= 0:
            continue
        tree_rows, tree_cols, col_parents = [root], [], []
        in_tree = np.zeros(size, bool)
        reach, reach_parents, reached = [], [], np.zeros(size, bool)
        _grow(_tight_columns(root, weight, lx, ly), 0, reach, reach_parents,
              reached)
        while True:
            if len(reach) == len(tree_cols):
                rows = np.asarray(tree_rows)
                slack = lx[rows, None] + ly[None] - weight[rows]
                delta = slack[:, ~in_tree].min()
                lx[rows] -= delta
                ly[np.asarray(tree_cols, np.int64)] += delta
                reach, reach_parents = [], []
                reached[:] = False
                for pos, row in enumerate(tree_rows):
                    _grow(_tight_columns(row, weight, lx, ly), pos, reach,
                          reach_parents, reached)
            pick = next(k for k, col in enumerate(reach) if not in_tree[col])
            col = reach[pick]
            in_tree[col] = True
            tree_cols.append(col)
            col_parents.append(reach_parents[pick])
            owner = col_match[col]
            if owner < 0:
                _augment(tree_rows, tree_cols, col_parents, row_match,
                         col_match)
                break
            tree_rows.append(int(owner))
            _grow(_tight_columns(owner, weight, lx, ly),
                  len(tree_rows) - 1, reach, reach_parents, reached)
    return row_match


def assign_predictions(weight: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """Matched (prediction, ground truth) pairs of a rectangular matrix.

    Pads ``weight`` to a square with zero weights, solves it with
    :func:`kuhn_munkres` and keeps the pairs of positive weight (the
    pairs that cannot match weigh 0, see :func:`quantized_iou_weights`).

    Args:
        weight (np.ndarray): (P, G) integer weights, 0 where a pair cannot
            match.

    Returns:
        tuple[np.ndarray, np.ndarray]: Row and column indices of the
        matched pairs.
    """
    num_pred, num_gt = weight.shape
    size = max(num_pred, num_gt)
    if num_pred == 0 or num_gt == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    square = np.zeros((size, size), np.int64)
    square[:num_pred, :num_gt] = weight
    cols = kuhn_munkres(square)[:num_pred]
    rows = np.flatnonzero(cols < num_gt)
    rows = rows[weight[rows, cols[rows]] > 0]
    return rows, cols[rows]
