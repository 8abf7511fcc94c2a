# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Waymo 3D detection AP / APH, in numpy, as the official metric op.

Re-implements, on the CPU and without TensorFlow, the official
``waymo_open_dataset`` detection metric (``detection_metrics.cc``,
``metrics_utils.cc``, ``breakdown_generator.cc``, ``matcher.cc``) with
``box_type: TYPE_3D``, ``matcher_type: TYPE_HUNGARIAN`` and the breakdowns
OBJECT_TYPE and RANGE at LEVEL_1 and LEVEL_2, down to its float32 steps:

- inputs are float32 as the op's tensors (boxes (cx, cy, cz, l, w, h,
  heading) in the vehicle frame, gravity centre; scores);
- per frame and per breakdown shard (object type; object type x range
  [0, 30), [30, 50), [50, inf) of the 3D centre distance), predictions and
  ground truths are sharded independently; for every score cutoff
  (0, 0.01, ..., 1, float32; ``score >= cutoff`` in float32) the
  predictions above it are matched to the ground truths by the official
  Hungarian matcher: float32 IoU (:mod:`.waymo_box_iou`), pairs with
  ``iou >= threshold`` (float32) weighted ``round(iou * 1e6)``, its
  Kuhn-Munkres tie-breaking (:mod:`.waymo_hungarian`); the per-cutoff
  counts come from :func:`shard_counts`, which solves only where a
  cutoff can change the result;
- TP: matched prediction (at any GT level); FP: unmatched prediction; FN:
  unmatched GT whose level is <= the breakdown level (LEVEL_2 includes
  LEVEL_1);
- heading accuracy of a TP: ``1 - min(|d|, 2 pi - |d|) / pi`` of the
  headings wrapped to [-pi, pi) (float32 as ``ComputeHeadingAccuracy``);
  precision = TP / (TP + FP), APH precision = sum(accuracy) / (TP + FP),
  recall = TP / (TP + FN) for both, in float32; recall 0 -> precision 1;
- AP (``ComputeMeanAveragePrecision``, float32): max precision per
  recall, plus (recall 0, precision 1); walking from high to low recall,
  the running max precision, with extra points inserted wherever two
  recalls are more than ``desired_recall_delta`` = 0.05 apart; the
  recall-0 point takes the precision of its neighbour; trapezoidal area.

Sums of heading accuracy are float32 in the op's order (per frame in
prediction order, then frame after frame). What stays apart from the op:
the BEV intersection is shapely's (the same area up to float64 rounding),
so a float32 IoU within an ulp of a rounding boundary could round the
other way.
"""
from typing import Dict, Iterator, List, Optional, Sequence, Tuple

import numpy as np

from .waymo_box_iou import CX, CY, CZ, HEADING, circles_overlap, paired_iou_3d
from .waymo_hungarian import MAX_IOU_WEIGHT, can_match, quantized_iou_weights
from .waymo_shard_counts import FN, FP, SUM_HA, TP, shard_counts

__all__ = [
    'WaymoDetectionEval', 'waymo_detection_metrics', 'heading_accuracy',
    'mean_average_precision', 'range_bins', 'WAYMO_TYPES', 'TYPE_NAMES',
    'RANGE_BINS', 'LEVELS', 'DEFAULT_IOU_THRS', 'SCORE_CUTOFFS',
    'DESIRED_RECALL_DELTA'
]

#: Waymo ``Label.Type`` of each mmdet3d class name.
WAYMO_TYPES = {'Car': 1, 'Pedestrian': 2, 'Cyclist': 4}
#: Printed name of each Waymo type.
TYPE_NAMES = {1: 'Vehicle', 2: 'Pedestrian', 4: 'Cyclist'}
#: RANGE breakdown edges (m) and names, as ``BreakdownGeneratorRange``.
RANGE_BINS = ((0.0, 30.0, '[0, 30)'), (30.0, 50.0, '[30, 50)'),
              (50.0, np.inf, '[50, +inf)'))
LEVELS = (1, 2)
#: Default IoU thresholds per Waymo type (official challenge config).
DEFAULT_IOU_THRS = {1: 0.7, 2: 0.5, 4: 0.5}
#: ``Config.score_cutoffs`` of the official examples: 0, 0.01, ..., 1.
SCORE_CUTOFFS = tuple(np.round(np.arange(101) * 0.01, 2).tolist())
#: ``Config.desired_recall_delta`` default.
DESIRED_RECALL_DELTA = 0.05
#: ``kError`` of ``ComputeMeanAveragePrecision``.
RECALL_EPS = 1e-6
#: Candidate pairs whose IoU is computed at a time (bounds the memory).
PAIR_CHUNK = 1 << 16
#: Per-object keys of a prediction / ground-truth frame dict.
_PRED_KEYS = ('box', 'type', 'score')
_GT_KEYS = ('box', 'type', 'level')


def _normalize_angle(rad: np.ndarray) -> np.ndarray:
    """Wrap to [-pi, pi) in float64 as the official ``NormalizeAngle``."""
    period = 2 * np.pi
    shifted = rad + np.pi
    modulo = shifted - np.trunc(shifted * (1 / period)) * period
    wrapped = np.where(modulo >= 0, modulo,
                       np.where(period + modulo >= period, 0.0,
                                period + modulo))
    return wrapped - np.pi


def heading_accuracy(pred_heading: np.ndarray,
                     gt_heading: np.ndarray) -> np.ndarray:
    """Waymo heading accuracy ``1 - min(|d|, 2 pi - |d|) / pi``.

    With the official float32 / float64 steps: wrapped headings and their
    difference in float32, the rest in float64, the result in float32.

    Args:
        pred_heading (np.ndarray): Predicted headings (rad).
        gt_heading (np.ndarray): GT headings (rad), same shape.

    Returns:
        np.ndarray: float64 accuracies in [0, 1] (float32 values).
    """
    pred = _normalize_angle(np.asarray(pred_heading, np.float64))
    gt = _normalize_angle(np.asarray(gt_heading, np.float64))
    diff = np.abs(pred.astype(np.float32) -
                  gt.astype(np.float32)).astype(np.float64)
    wrapped = (2.0 * np.pi - diff).astype(np.float32).astype(np.float64)
    diff = np.where(diff > np.pi, wrapped, diff)
    acc = np.clip(1.0 - diff / np.pi, 0.0, 1.0)
    return acc.astype(np.float32).astype(np.float64)


def mean_average_precision(precisions: Sequence[float],
                           recalls: Sequence[float],
                           recall_delta: float = DESIRED_RECALL_DELTA
                           ) -> float:
    """AP as Waymo's ``ComputeMeanAveragePrecision`` (module doc).

    Float32 throughout, as the official code (recalls are float32 map
    keys; each trapezoid is added in float64 and stored in float32).

    Args:
        precisions (Sequence[float]): Precision per score cutoff.
        recalls (Sequence[float]): Recall per score cutoff.
        recall_delta (float): Max recall gap. Defaults to 0.05.

    Returns:
        float: The area under the interpolated PR curve.
    """
    f32 = np.float32
    if len(precisions) == 0:
        return 0.0
    best = {f32(0.0): f32(1.0)}
    for prec, rec in zip(np.asarray(precisions, f32),
                         np.asarray(recalls, f32)):
        best[rec] = max(best.get(rec, f32(0.0)), prec)
    delta = f32(recall_delta)
    max_gap = delta + f32(RECALL_EPS)
    curve = []  # (precision, recall), recall descending
    last_recall, max_prec = min(best), f32(0.0)
    for rec in sorted(best, reverse=True):
        while last_recall - rec > max_gap:
            last_recall = last_recall - delta
            curve.append((max_prec, last_recall))
        max_prec = max(best[rec], max_prec)
        curve.append((max_prec, rec))
        last_recall = rec
    if len(curve) >= 2:
        curve[-1] = (curve[-2][0], curve[-1][1])
    area = f32(0.0)
    for (p0, r0), (p1, r1) in zip(curve[:-1], curve[1:]):
        area = f32(float(area) + 0.5 * float(r0 - r1) * float(p0 + p1))
    return float(area)


def range_bins(boxes: np.ndarray) -> np.ndarray:
    """Index into ``RANGE_BINS`` of each box's centre distance.

    Args:
        boxes (np.ndarray): (N, 7) Waymo boxes.

    Returns:
        np.ndarray: (N, ) int64 bin indices.
    """
    x, y, z = boxes[:, CX], boxes[:, CY], boxes[:, CZ]
    dist = np.sqrt(x * x + y * y + z * z)
    edges = np.array([high for _, high, _ in RANGE_BINS[:-1]])
    return np.searchsorted(edges, dist, side='right')


def _flatten(frames: List[dict], keys: Sequence[str]) -> Dict[str, np.ndarray]:
    """Concatenate per-frame arrays, float32 as the op's inputs, + frame."""
    dtypes = dict(box=np.float32, type=np.int64, score=np.float32,
                  level=np.int64)
    out = {}
    for key in keys:
        shape = (-1, 7) if key == 'box' else (-1, )
        arrays = [np.asarray(f[key], dtypes[key]).reshape(shape)
                  for f in frames]
        empty = np.zeros((0, 7) if key == 'box' else 0, dtypes[key])
        out[key] = np.concatenate(arrays) if arrays else empty
    out['box'] = out['box'].astype(np.float64)
    sizes = [len(np.asarray(f['type']).reshape(-1)) for f in frames]
    out['frame'] = np.repeat(np.arange(len(frames)), sizes)
    return out


def _pairs_with_equal_keys(key_a: np.ndarray, key_b: np.ndarray,
                           max_pairs: int
                           ) -> Iterator[Tuple[np.ndarray, np.ndarray]]:
    """All (i, j) with ``key_a[i] == key_b[j]``, in chunks.

    Yields the pairs of whole groups of equal keys, about ``max_pairs`` at a
    time (more if one group is larger).
    """
    order_a = np.argsort(key_a, kind='stable')
    order_b = np.argsort(key_b, kind='stable')
    uniq_a, start_a, count_a = np.unique(key_a[order_a], return_index=True,
                                         return_counts=True)
    uniq_b, start_b, count_b = np.unique(key_b[order_b], return_index=True,
                                         return_counts=True)
    _, ia, ib = np.intersect1d(uniq_a, uniq_b, assume_unique=True,
                               return_indices=True)
    start_a, start_b = start_a[ia], start_b[ib]
    num_a, num_b = count_a[ia], count_b[ib]
    sizes = num_a * num_b
    ends = np.cumsum(sizes)
    first_group = 0
    while first_group < len(sizes):
        done = ends[first_group] - sizes[first_group]
        last = max(np.searchsorted(ends, done + max_pairs, side='right'),
                   first_group + 1)
        groups = np.arange(first_group, last)
        group = np.repeat(groups, sizes[groups])
        local = np.arange(len(group)) - np.repeat(
            ends[groups] - sizes[groups] - done, sizes[groups])
        yield (order_a[start_a[group] + local // num_b[group]],
               order_b[start_b[group] + local % num_b[group]])
        first_group = last


class WaymoDetectionEval:
    """Waymo AP / APH of one set of frames, for any IoU thresholds.

    The IoUs of the pairs that can match (same frame, same type, BEV
    circles overlapping) are computed once, so that several threshold sets
    cost one IoU pass.

    Args:
        preds (list[dict]): Per frame: ``box`` (N, 7) Waymo boxes,
            ``type`` (N, ) Waymo types, ``score`` (N, ).
        gts (list[dict]): Per frame (same order): ``box`` (M, 7), ``type``
            (M, ), ``level`` (M, ) 1 or 2.
        types (Sequence[int]): Waymo types to evaluate. Defaults to the
            keys of ``DEFAULT_IOU_THRS``.
    """

    def __init__(self, preds: List[dict], gts: List[dict],
                 types: Sequence[int] = tuple(DEFAULT_IOU_THRS)) -> None:
        if len(preds) != len(gts):
            raise ValueError(f'{len(preds)} prediction frames, '
                             f'{len(gts)} ground-truth frames')
        self.types = tuple(types)
        self.pred = _flatten(preds, _PRED_KEYS)
        self.gt = _flatten(gts, _GT_KEYS)
        self.pred['range'] = range_bins(self.pred['box'])
        self.gt['range'] = range_bins(self.gt['box'])
        num_types = int(
            np.max(np.r_[self.types, self.pred['type'], self.gt['type'],
                         0])) + 1
        pred_key = np.where(np.isin(self.pred['type'], self.types),
                            self.pred['frame'] * num_types + self.pred['type'],
                            -1)
        pred_box, gt_box = self.pred['box'], self.gt['box']
        chunks = [(np.zeros(0, np.int64), np.zeros(0, np.int64),
                   np.zeros(0, np.float32))]
        for pred_idx, gt_idx in _pairs_with_equal_keys(
                pred_key, self.gt['frame'] * num_types + self.gt['type'],
                PAIR_CHUNK):
            near = circles_overlap(pred_box[pred_idx], gt_box[gt_idx])
            pred_idx, gt_idx = pred_idx[near], gt_idx[near]
            chunks.append((pred_idx, gt_idx,
                           paired_iou_3d(pred_box[pred_idx],
                                         gt_box[gt_idx]).astype(np.float32)))
        pred_idx, gt_idx, iou = (np.concatenate(c) for c in zip(*chunks))
        order = np.lexsort((gt_idx, pred_idx))
        self.pair_pred, self.pair_gt = pred_idx[order], gt_idx[order]
        self.pair_iou = iou[order]
        self.pair_weight = quantized_iou_weights(self.pair_iou)
        self.pair_heading_acc = heading_accuracy(
            self.pred['box'][self.pair_pred, HEADING],
            self.gt['box'][self.pair_gt, HEADING])

    def _shard(self, pred_mask: np.ndarray, gt_mask: np.ndarray,
               edge_mask: np.ndarray, nsel: np.ndarray,
               num_cutoffs: int) -> np.ndarray:
        """(levels, cutoffs, counts) of one breakdown shard."""
        pred_idx, gt_idx = np.flatnonzero(pred_mask), np.flatnonzero(gt_mask)
        pred_local = np.cumsum(pred_mask) - 1
        gt_local = np.cumsum(gt_mask) - 1
        edge = edge_mask & pred_mask[self.pair_pred] & gt_mask[self.pair_gt]
        return shard_counts(
            self.pred['frame'][pred_idx], nsel[pred_idx],
            self.gt['frame'][gt_idx], self.gt['level'][gt_idx],
            pred_local[self.pair_pred[edge]], gt_local[self.pair_gt[edge]],
            self.pair_weight[edge], self.pair_heading_acc[edge], num_cutoffs,
            LEVELS)

    def metrics(self,
                iou_thrs: Optional[Dict[int, float]] = None,
                score_cutoffs: Sequence[float] = SCORE_CUTOFFS,
                recall_delta: float = DESIRED_RECALL_DELTA
                ) -> Dict[str, float]:
        """AP / APH per type, level and range.

        Args:
            iou_thrs (dict[int, float], optional): IoU threshold per Waymo
                type (types among ``self.types``), each in [5e-7, 1].
                Defaults to 0.7 vehicle, 0.5 pedestrian / cyclist.
            score_cutoffs (Sequence[float]): Score cutoffs. Defaults to
                0, 0.01, ..., 1.
            recall_delta (float): ``desired_recall_delta``. Defaults to
                0.05.

        Returns:
            dict[str, float]: e.g. ``'Vehicle/L1 AP3D'``,
            ``'Vehicle/L2 APH3D [30, 50)'``.
        """
        iou_thrs = dict(DEFAULT_IOU_THRS if iou_thrs is None else iou_thrs)
        for wtype, thr in iou_thrs.items():
            if wtype not in self.types:
                raise ValueError(f'type {wtype} not among {self.types}')
            # a pair that can match must weigh > 0 (see waymo_hungarian)
            if not 0 < quantized_iou_weights(thr) <= MAX_IOU_WEIGHT:
                raise ValueError(f'IoU threshold {thr} outside [5e-7, 1]')
        cutoffs = np.sort(np.asarray(score_cutoffs, np.float32))
        nsel = np.searchsorted(cutoffs, self.pred['score'], side='right')
        results = {}
        for wtype, thr in iou_thrs.items():
            edge_ok = can_match(self.pair_iou, thr) & (
                self.pred['type'][self.pair_pred] == wtype)
            pred_type = self.pred['type'] == wtype
            gt_type = self.gt['type'] == wtype
            shards = {'': (pred_type, gt_type)}
            for idx, (_, _, name) in enumerate(RANGE_BINS):
                shards[' ' + name] = (pred_type & (self.pred['range'] == idx),
                                      gt_type & (self.gt['range'] == idx))
            for shard, (pred_mask, gt_mask) in shards.items():
                counts = self._shard(pred_mask, gt_mask, edge_ok, nsel,
                                     len(cutoffs))
                for level, level_counts in zip(LEVELS, counts):
                    ap, aph = _metrics_from_counts(level_counts, recall_delta)
                    name = f'{TYPE_NAMES[wtype]}/L{level}'
                    results[f'{name} AP3D{shard}'] = ap
                    results[f'{name} APH3D{shard}'] = aph
        return results


def _metrics_from_counts(counts: np.ndarray,
                         recall_delta: float) -> Tuple[float, float]:
    """(AP, APH) from (num_cutoffs, NUM_COUNTS) counts, float32 P / R."""
    f32 = np.float32
    tp, fp, fn = (counts[:, k].astype(np.int64) for k in (TP, FP, FN))
    sum_ha = counts[:, SUM_HA].astype(f32)
    detections = (tp + fp).astype(f32)
    positives = (tp + fn).astype(f32)
    with np.errstate(divide='ignore', invalid='ignore'):
        prec = np.where(tp + fp > 0, tp.astype(f32) / detections, f32(0))
        prec_ha = np.where(tp + fp > 0, sum_ha / detections, f32(0))
        rec = np.where(tp + fn > 0, tp.astype(f32) / positives, f32(0))
    prec = np.where(rec == 0, f32(1), prec)
    prec_ha = np.where(rec == 0, f32(1), prec_ha)
    return (mean_average_precision(prec, rec, recall_delta),
            mean_average_precision(prec_ha, rec, recall_delta))


def waymo_detection_metrics(preds: List[dict],
                            gts: List[dict],
                            iou_thrs: Optional[Dict[int, float]] = None,
                            score_cutoffs: Sequence[float] = SCORE_CUTOFFS,
                            recall_delta: float = DESIRED_RECALL_DELTA
                            ) -> Dict[str, float]:
    """Waymo AP / APH per type, level and range (see the module doc).

    Args:
        preds (list[dict]): Per frame: ``box`` (N, 7) Waymo boxes,
            ``type`` (N, ) Waymo types, ``score`` (N, ).
        gts (list[dict]): Per frame (same order): ``box`` (M, 7), ``type``
            (M, ), ``level`` (M, ) 1 or 2.
        iou_thrs (dict[int, float], optional): IoU threshold per Waymo
            type. Defaults to 0.7 vehicle, 0.5 pedestrian / cyclist.
        score_cutoffs (Sequence[float]): Score cutoffs. Defaults to
            0, 0.01, ..., 1.
        recall_delta (float): ``desired_recall_delta``. Defaults to 0.05.

    Returns:
        dict[str, float]: e.g. ``'Vehicle/L1 AP3D'``,
        ``'Vehicle/L2 APH3D [30, 50)'``.
    """
    iou_thrs = dict(DEFAULT_IOU_THRS if iou_thrs is None else iou_thrs)
    return WaymoDetectionEval(preds, gts, tuple(iou_thrs)).metrics(
        iou_thrs, score_cutoffs, recall_delta)
