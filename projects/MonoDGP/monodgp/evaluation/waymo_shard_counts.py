# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""TP / FP / FN / heading-accuracy counts of a breakdown shard per cutoff.

The official metric matches, for every frame, breakdown shard and score
cutoff, the predictions with ``score >= cutoff`` to the ground truths
(:mod:`.waymo_hungarian`), i.e. it solves one assignment per cutoff. The
same counts follow from far fewer solves:

- the matching decomposes into the connected components of the graph of
  pairs that can match (IoU >= threshold); a prediction or ground truth
  without such a pair is never matched;
- a component with one ground truth (most of them: one detection of an
  object, or duplicates of it) matches the ground truth to the selected
  prediction of largest weight, the first in input order among equal
  weights, which is the official matcher's choice (it takes rows in order
  and an earlier row keeps a column that a later row only ties). The
  winner for every cutoff is a running maximum over the component's
  predictions sorted by decreasing score, for all such components at once;
- a component with several ground truths (ground truths that overlap each
  other) is solved by :func:`assign_predictions` on the frame's whole
  shard matrix, once per distinct selection of the frame's predictions
  (the official matrix, so its choice among equal-weight assignments);
- the counts are sums over frames of step functions of the cutoff index,
  accumulated as differences and summed once; the heading accuracies are
  summed in the official float32 order (per frame in prediction order,
  then over the frames in order), so that APH agrees to the bit.

Cutoffs are handled by index: a prediction is selected at the cutoffs of
index ``< n_sel``, its number of (ascending) cutoffs at or below its
score.
"""
from typing import Sequence

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from .waymo_hungarian import MAX_IOU_WEIGHT, assign_predictions

__all__ = ['shard_counts', 'TP', 'FP', 'FN', 'SUM_HA', 'NUM_COUNTS']

#: Layout of the last axis of :func:`shard_counts`.
TP, FP, FN, SUM_HA = range(4)
NUM_COUNTS = 4


class _Steps:
    """Counts per cutoff index, accumulated from intervals of cutoffs.

    TP and matched-GT counts are integer step functions, kept as
    differences. The heading accuracies are kept as true positives
    (frame, cutoff interval, prediction, accuracy) and summed as the
    official metric does (:func:`_official_sum`).

    Args:
        num_cutoffs (int): Number of cutoff indices.
        num_levels (int): Number of difficulty levels (matched GT count).
    """

    def __init__(self, num_cutoffs: int, num_levels: int) -> None:
        self.num_cutoffs = num_cutoffs
        self.tp = np.zeros(num_cutoffs + 1)
        self.matched = np.zeros((num_levels, num_cutoffs + 1))
        self.positives = []

    def _add(self, diff: np.ndarray, low: np.ndarray, high: np.ndarray,
             value) -> None:
        """Add ``value`` on the cutoff indices [low, high) of ``diff``."""
        size = self.num_cutoffs + 1
        diff += np.bincount(low, np.broadcast_to(value, low.shape),
                            minlength=size)
        diff -= np.bincount(high, np.broadcast_to(value, high.shape),
                            minlength=size)

    def add_counts(self, low: np.ndarray, high: np.ndarray, tp,
                   matched: np.ndarray) -> None:
        """Add TPs and matched ground truths on [low, high).

        Args:
            low (np.ndarray): (K, ) first cutoff indices.
            high (np.ndarray): (K, ) end cutoff indices.
            tp (np.ndarray | float): (K, ) true positives.
            matched (np.ndarray): (num_levels, K) matched ground truths
                that count at each level.
        """
        self._add(self.tp, low, high, tp)
        for diff, value in zip(self.matched, matched):
            self._add(diff, low, high, value)

    def add_positives(self, frame: np.ndarray, low: np.ndarray,
                      high: np.ndarray, pred: np.ndarray,
                      heading_acc: np.ndarray) -> None:
        """Record true positives ``pred`` on the cutoffs [low, high).

        Args:
            frame, low, high, pred, heading_acc (np.ndarray): (K, ) frame,
                cutoff interval, prediction and heading accuracy of each.
        """
        self.positives.append((frame, low, high, pred, heading_acc))

    def values(self):
        """(tp, sum_ha, matched) per cutoff index."""
        size = self.num_cutoffs
        positives = [np.concatenate(col) for col in zip(*self.positives)]
        sum_ha = (_official_sum(*positives, size)
                  if positives else np.zeros(size, np.float32))
        return (np.cumsum(self.tp)[:size], sum_ha,
                np.cumsum(self.matched, axis=1)[:, :size])


def _group_ranks(sorted_keys: np.ndarray):
    """Group index and rank inside the group of sorted keys."""
    first = np.r_[True, sorted_keys[1:] != sorted_keys[:-1]]
    starts = np.flatnonzero(first)
    rank = np.arange(len(sorted_keys)) - np.repeat(
        starts, np.diff(np.r_[starts, len(sorted_keys)]))
    return np.cumsum(first) - 1, rank, starts


def _expand(start: np.ndarray, length: np.ndarray):
    """Which range and which index of ``start + arange(length)`` rows."""
    owner = np.repeat(np.arange(len(start)), length)
    offset = np.arange(length.sum()) - np.repeat(
        np.cumsum(length) - length, length)
    return owner, start[owner] + offset


def _official_sum(frame: np.ndarray, low: np.ndarray, high: np.ndarray,
                  pred: np.ndarray, heading_acc: np.ndarray,
                  num_cutoffs: int) -> np.ndarray:
    """Sums of heading accuracy per cutoff, in the official float32 order.

    The official metric adds the accuracies of a frame's true positives in
    prediction order in float32, then adds the frames' sums in frame order
    in float32. The cutoff axis of each frame is cut where its set of true
    positives changes; each piece is summed once.

    Args:
        frame, low, high, pred, heading_acc (np.ndarray): (K, ) true
            positives (see :meth:`_Steps.add_positives`).
        num_cutoffs (int): Number of cutoff indices.

    Returns:
        np.ndarray: (num_cutoffs, ) float32 sums.
    """
    keep = high > low
    frame, low, high, pred = frame[keep], low[keep], high[keep], pred[keep]
    heading_acc = heading_acc[keep].astype(np.float32)
    if len(frame) == 0:
        return np.zeros(num_cutoffs, np.float32)
    stride = num_cutoffs + 1
    bounds = np.unique(np.r_[frame * stride + low, frame * stride + high])
    first = np.searchsorted(bounds, frame * stride + low)
    owner, piece = _expand(first,
                           np.searchsorted(bounds, frame * stride + high) -
                           first)
    order = np.lexsort((pred[owner], piece))
    piece, values = piece[order], heading_acc[owner[order]]
    group, rank, starts = _group_ranks(piece)
    sums = np.zeros(len(starts), np.float32)
    for step in range(rank.max() + 1):
        at = rank == step
        sums[group[at]] = sums[group[at]] + values[at]
    piece = piece[starts]
    piece_frame = bounds[piece] // stride
    piece_low = bounds[piece] - piece_frame * stride
    piece_high = bounds[piece + 1] - piece_frame * stride
    frames, row = np.unique(piece_frame, return_inverse=True)
    per_frame = np.zeros((len(frames), num_cutoffs), np.float32)
    owner, col = _expand(piece_low, piece_high - piece_low)
    per_frame[row[owner], col] = sums[owner]
    return np.cumsum(per_frame, axis=0, dtype=np.float32)[-1]


def _components(num_pred: int, num_gt: int, edge_pred: np.ndarray,
                edge_gt: np.ndarray):
    """Component of every edge and number of ground truths per component."""
    nodes = num_pred + num_gt
    graph = coo_matrix((np.ones(len(edge_pred)), (edge_pred,
                                                  num_pred + edge_gt)),
                       shape=(nodes, nodes))
    _, label = connected_components(graph, directed=False)
    gt_label = label[num_pred + np.unique(edge_gt)]
    num_gts = np.bincount(gt_label, minlength=label.max() + 1)
    return label[edge_pred], num_gts


def _single_gt_components(steps: _Steps, pred_frame: np.ndarray,
                          pred_nsel: np.ndarray, gt_counts: np.ndarray,
                          comp: np.ndarray, edge_pred: np.ndarray,
                          edge_gt: np.ndarray, weight: np.ndarray,
                          heading_acc: np.ndarray) -> None:
    """Counts of the components with one ground truth (module doc).

    Args:
        steps (_Steps): Accumulator.
        pred_frame (np.ndarray): (P, ) frame of each prediction.
        pred_nsel (np.ndarray): (P, ) selected-cutoff counts.
        gt_counts (np.ndarray): (num_levels, G) whether each ground truth
            counts at each level.
        comp (np.ndarray): (E, ) component of each edge.
        edge_pred, edge_gt, weight, heading_acc (np.ndarray): (E, ) edges.
    """
    if len(comp) == 0:
        return
    # rank of each prediction in its component by input order
    by_index = np.lexsort((edge_pred, comp))
    rank = np.empty(len(comp), np.int64)
    rank[by_index] = _group_ranks(comp[by_index])[1]
    span = rank.max() + 1
    # decreasing score inside each component
    nsel = pred_nsel[edge_pred]
    order = np.lexsort((-nsel, comp))
    comp, nsel, rank, edge_pred, edge_gt, weight, heading_acc = (
        arr[order] for arr in (comp, nsel, rank, edge_pred, edge_gt, weight,
                               heading_acc))
    group, _, heads = _group_ranks(comp)
    # larger weight wins, then the earlier prediction; keys are unique
    key = (group * (MAX_IOU_WEIGHT + 1) + weight) * span + (span - 1 - rank)
    winner = np.argsort(key)[np.searchsorted(
        np.sort(key), np.maximum.accumulate(key))]
    # the predictions up to edge i are the selection on the cutoffs
    # [nsel of the next edge of the component (0 if none), nsel_i)
    has_next = np.r_[group[1:] == group[:-1], False]
    low = np.where(has_next, np.r_[nsel[1:], 0], 0)
    steps.add_positives(pred_frame[edge_pred[winner]], low, nsel,
                        edge_pred[winner], heading_acc[winner])
    # one TP while any prediction of the component is selected
    steps.add_counts(np.zeros(len(heads), np.int64), nsel[heads], 1.0,
                     gt_counts[:, edge_gt[heads]].astype(np.float64))


def _frame_assignments(steps: _Steps, frame: int, frame_preds: np.ndarray,
                       frame_gts: np.ndarray, pred_nsel: np.ndarray,
                       gt_counts: np.ndarray, solve_pred: np.ndarray,
                       edge_pred: np.ndarray, edge_gt: np.ndarray,
                       weight: np.ndarray, heading_acc: np.ndarray) -> None:
    """Counts of one frame's components with several ground truths.

    Args:
        steps (_Steps): Accumulator.
        frame (int): The frame.
        frame_preds (np.ndarray): The frame's predictions (shard indices).
        frame_gts (np.ndarray): The frame's ground truths.
        pred_nsel (np.ndarray): (P, ) selected-cutoff counts.
        gt_counts (np.ndarray): (num_levels, G) level masks.
        solve_pred (np.ndarray): (P, ) bool, predictions whose counts
            come from the assignment.
        edge_pred, edge_gt, weight, heading_acc (np.ndarray): The frame's
            edges.
    """
    rows = np.searchsorted(frame_preds, edge_pred)
    cols = np.searchsorted(frame_gts, edge_gt)
    full_weight = np.zeros((len(frame_preds), len(frame_gts)), np.int64)
    full_weight[rows, cols] = weight
    full_ha = np.zeros(full_weight.shape)
    full_ha[rows, cols] = heading_acc
    nsel = pred_nsel[frame_preds]
    solve = solve_pred[frame_preds]
    bounds = np.unique(np.r_[0, nsel])
    for low, high in zip(bounds[:-1], bounds[1:]):
        selected = np.flatnonzero(nsel >= high)
        match_rows, match_cols = assign_predictions(full_weight[selected])
        keep = solve[selected[match_rows]]
        match_rows, match_cols = selected[match_rows[keep]], match_cols[keep]
        num = len(match_rows)
        steps.add_counts(
            np.array([low]), np.array([high]), float(num),
            gt_counts[:, frame_gts[match_cols]].sum(1, keepdims=True))
        steps.add_positives(np.full(num, frame), np.full(num, low),
                            np.full(num, high), frame_preds[match_rows],
                            full_ha[match_rows, match_cols])


def shard_counts(pred_frame: np.ndarray, pred_nsel: np.ndarray,
                 gt_frame: np.ndarray, gt_level: np.ndarray,
                 edge_pred: np.ndarray, edge_gt: np.ndarray,
                 weight: np.ndarray, heading_acc: np.ndarray,
                 num_cutoffs: int, levels: Sequence[int]) -> np.ndarray:
    """TP, FP, FN and sum of heading accuracy per level and cutoff.

    Summed over the frames of one breakdown shard (module doc). Edges are
    the pairs that can match (IoU >= threshold), with their quantised
    weights.

    Args:
        pred_frame (np.ndarray): (P, ) frame of each prediction,
            non-decreasing (predictions in input order inside a frame).
        pred_nsel (np.ndarray): (P, ) number of cutoffs (ascending) at or
            below each score.
        gt_frame (np.ndarray): (G, ) frame of each ground truth,
            non-decreasing.
        gt_level (np.ndarray): (G, ) difficulty level (1 or 2).
        edge_pred (np.ndarray): (E, ) prediction of each edge.
        edge_gt (np.ndarray): (E, ) ground truth of each edge.
        weight (np.ndarray): (E, ) int64 weights, > 0.
        heading_acc (np.ndarray): (E, ) heading accuracy of each pair.
        num_cutoffs (int): Number of score cutoffs.
        levels (Sequence[int]): Breakdown levels; a ground truth is a FN
            at level L if unmatched and its level is <= L.

    Returns:
        np.ndarray: (len(levels), num_cutoffs, NUM_COUNTS) float64 counts
        (``TP``, ``FP``, ``FN``, ``SUM_HA``).
    """
    pred_nsel = np.asarray(pred_nsel, np.int64)
    gt_counts = np.asarray(gt_level)[None] <= np.asarray(levels)[:, None]
    steps = _Steps(num_cutoffs, len(levels))
    if len(edge_pred):
        comp, comp_gts = _components(len(pred_nsel), len(gt_level),
                                     edge_pred, edge_gt)
        single = comp_gts[comp] == 1
        _single_gt_components(steps, pred_frame, pred_nsel, gt_counts,
                              comp[single], edge_pred[single],
                              edge_gt[single], weight[single],
                              heading_acc[single])
        solve_pred = np.zeros(len(pred_nsel), bool)
        solve_pred[edge_pred[~single]] = True
        edge_frame = pred_frame[edge_pred]
        for frame in np.unique(pred_frame[solve_pred]):
            frame_preds = np.arange(*np.searchsorted(pred_frame,
                                                     [frame, frame + 1]))
            frame_gts = np.arange(*np.searchsorted(gt_frame,
                                                   [frame, frame + 1]))
            in_frame = edge_frame == frame
            _frame_assignments(steps, frame, frame_preds, frame_gts,
                               pred_nsel, gt_counts, solve_pred,
                               edge_pred[in_frame], edge_gt[in_frame],
                               weight[in_frame], heading_acc[in_frame])
    tp, sum_ha, matched = steps.values()
    selected = len(pred_nsel) - np.cumsum(
        np.bincount(pred_nsel, minlength=num_cutoffs + 1))[:num_cutoffs]
    counts = np.zeros((len(levels), num_cutoffs, NUM_COUNTS))
    counts[:, :, TP] = tp
    counts[:, :, FP] = selected - tp
    counts[:, :, FN] = gt_counts.sum(1)[:, None] - matched
    counts[:, :, SUM_HA] = sum_ha
    return counts
