# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Waymo 3D detection AP / APH for front-camera predictions, in numpy.

Re-implements, on the CPU and without TensorFlow, the protocol of the
official ``waymo_open_dataset`` detection metric (``detection_metrics.cc``,
``metrics_utils.cc``, ``breakdown_generator.cc``, ``matcher.cc``) with
``box_type: TYPE_3D``, ``matcher_type: TYPE_HUNGARIAN`` and the breakdowns
OBJECT_TYPE and RANGE at LEVEL_1 and LEVEL_2:

- boxes are (cx, cy, cz, l, w, h, heading) in the vehicle (mmdet3d
  "LiDAR") frame, gravity centre; camera predictions are moved there with
  the frame's ``lidar2cam``;
- per frame and per breakdown shard (object type; object type x range
  [0, 30), [30, 50), [50, inf) of the 3D centre distance), predictions and
  ground truths are sharded independently; for every score cutoff
  (0, 0.01, ..., 1) the predictions with ``score >= cutoff`` are matched to
  the ground truths by a Hungarian assignment that maximises the summed 3D
  IoU over pairs with ``IoU >= threshold``;
- TP: matched prediction (at any GT level); FP: unmatched prediction; FN:
  unmatched GT whose level is <= the breakdown level (LEVEL_2 includes
  LEVEL_1; a GT is LEVEL_2 iff it has at most 5 LiDAR points);
- heading accuracy of a TP: ``1 - min(|d|, 2 pi - |d|) / pi``;
  precision = TP / (TP + FP), APH precision = sum(accuracy) / (TP + FP),
  recall = TP / (TP + FN) for both; recall 0 -> precision 1;
- AP (``ComputeMeanAveragePrecision``): max precision per recall, plus
  (recall 0, precision 1); walking from high to low recall, the running max
  precision, with extra points inserted wherever two recalls are more than
  ``desired_recall_delta`` = 0.05 apart; the recall-0 point takes the
  precision of its neighbour; trapezoidal area.

Optionally (``waymo_venv_python``) the official ops compute the same
numbers in a subprocess of a separate venv with ``waymo-open-dataset``.
"""
import json
import os.path as osp
import subprocess
import tempfile
from typing import Dict, List, Optional, Sequence

import numpy as np
import shapely
import torch
from mmengine.evaluator import BaseMetric
from mmengine.fileio import load
from mmengine.logging import MMLogger
from scipy.optimize import linear_sum_assignment

from mmdet3d.registry import METRICS
from mmdet3d.structures import Box3DMode, CameraInstance3DBoxes

from ..datasets.monodgp_waymo_dataset import waymo_cam_instances

__all__ = [
    'WaymoMonoMetric', 'waymo_detection_metrics', 'boxes_iou_3d',
    'bev_corners', 'bev_intersection',
    'mean_average_precision', 'heading_accuracy', 'camera_to_waymo_boxes',
    'WAYMO_TYPES', 'RANGE_BINS'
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
RECALL_EPS = 1e-6
#: Layout of a Waymo box.
CX, CY, CZ, LEN, WID, HGT, HEADING = range(7)


def heading_accuracy(pred_heading: np.ndarray,
                     gt_heading: np.ndarray) -> np.ndarray:
    """Waymo heading accuracy ``1 - min(|d|, 2 pi - |d|) / pi``.

    Args:
        pred_heading (np.ndarray): Predicted headings (rad).
        gt_heading (np.ndarray): GT headings (rad), same shape.

    Returns:
        np.ndarray: Accuracies in [0, 1].
    """
    diff = np.abs(np.mod(pred_heading - gt_heading + np.pi, 2 * np.pi) -
                  np.pi)
    return np.clip(1.0 - diff / np.pi, 0.0, 1.0)


def bev_corners(boxes: np.ndarray) -> np.ndarray:
    """BEV corners (counter-clockwise) of Waymo boxes.

    Args:
        boxes (np.ndarray): (N, 7) Waymo boxes (heading CCW from +x).

    Returns:
        np.ndarray: (N, 4, 2) corners.
    """
    boxes = np.asarray(boxes, np.float64).reshape(-1, 7)
    half = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]], np.float64) / 2
    local = half[None] * boxes[:, None, [LEN, WID]]
    cos, sin = np.cos(boxes[:, HEADING]), np.sin(boxes[:, HEADING])
    rot = np.stack([np.stack([cos, -sin], -1),
                    np.stack([sin, cos], -1)], -2)  # (N, 2, 2)
    return np.einsum('nij,nkj->nki', rot, local) + boxes[:, None, [CX, CY]]


def bev_intersection(boxes: np.ndarray,
                     query_boxes: np.ndarray) -> np.ndarray:
    """Exact BEV intersection areas of rotated rectangles.

    Convex-polygon intersection (shapely 2, vectorised over the pairs
    whose circumscribed circles overlap); exact also for degenerate cases
    (identical or edge-sharing boxes), where the KITTI rotated-IoU kernel
    (``rotate_iou_cpu``) may return 0 (mmdet3d #2839 / #2910).

    Args:
        boxes (np.ndarray): (N, 7) Waymo boxes.
        query_boxes (np.ndarray): (K, 7) Waymo boxes.

    Returns:
        np.ndarray: (N, K) areas.
    """
    boxes = np.asarray(boxes, np.float64).reshape(-1, 7)
    query_boxes = np.asarray(query_boxes, np.float64).reshape(-1, 7)
    out = np.zeros((len(boxes), len(query_boxes)))
    if out.size == 0:
        return out
    radius = np.hypot(boxes[:, LEN], boxes[:, WID]) / 2
    query_radius = np.hypot(query_boxes[:, LEN], query_boxes[:, WID]) / 2
    dist = np.linalg.norm(
        boxes[:, None, [CX, CY]] - query_boxes[None, :, [CX, CY]], axis=-1)
    rows, cols = np.nonzero(dist < radius[:, None] + query_radius[None])
    if len(rows) == 0:
        return out
    polys = shapely.polygons(bev_corners(boxes))
    query_polys = shapely.polygons(bev_corners(query_boxes))
    out[rows, cols] = shapely.area(
        shapely.intersection(polys[rows], query_polys[cols]))
    return out


def boxes_iou_3d(boxes: np.ndarray, query_boxes: np.ndarray) -> np.ndarray:
    """3D IoU of upright boxes (cx, cy, cz, l, w, h, heading).

    BEV intersection from :func:`bev_intersection` times the height
    overlap, as the official ``box_utils`` ``ComputeIoU3D``.

    Args:
        boxes (np.ndarray): (N, 7) Waymo boxes.
        query_boxes (np.ndarray): (K, 7) Waymo boxes.

    Returns:
        np.ndarray: (N, K) IoUs.
    """
    boxes = np.asarray(boxes, np.float64).reshape(-1, 7)
    query_boxes = np.asarray(query_boxes, np.float64).reshape(-1, 7)
    inter_bev = bev_intersection(boxes, query_boxes)
    top = np.minimum((boxes[:, CZ] + boxes[:, HGT] / 2)[:, None],
                     (query_boxes[:, CZ] + query_boxes[:, HGT] / 2)[None])
    bottom = np.maximum((boxes[:, CZ] - boxes[:, HGT] / 2)[:, None],
                        (query_boxes[:, CZ] - query_boxes[:, HGT] / 2)[None])
    inter = inter_bev * np.clip(top - bottom, 0.0, None)
    vol = boxes[:, LEN] * boxes[:, WID] * boxes[:, HGT]
    query_vol = query_boxes[:, LEN] * query_boxes[:, WID] * query_boxes[:,
                                                                        HGT]
    union = vol[:, None] + query_vol[None] - inter
    return np.where(union > 0, inter / np.maximum(union, 1e-12), 0.0)


def mean_average_precision(precisions: Sequence[float],
                           recalls: Sequence[float],
                           recall_delta: float = DESIRED_RECALL_DELTA
                           ) -> float:
    """AP as Waymo's ``ComputeMeanAveragePrecision`` (see module doc).

    Args:
        precisions (Sequence[float]): Precision per score cutoff.
        recalls (Sequence[float]): Recall per score cutoff.
        recall_delta (float): Max recall gap. Defaults to 0.05.

    Returns:
        float: The area under the interpolated PR curve.
    """
    if len(precisions) == 0:
        return 0.0
    best = {0.0: 1.0}
    for prec, rec in zip(precisions, recalls):
        best[float(rec)] = max(best.get(float(rec), 0.0), float(prec))
    curve = []  # (precision, recall), recall descending
    last_recall, max_prec = min(best), 0.0
    for rec in sorted(best, reverse=True):
        while last_recall - rec > recall_delta + RECALL_EPS:
            last_recall -= recall_delta
            curve.append((max_prec, last_recall))
        max_prec = max(best[rec], max_prec)
        curve.append((max_prec, rec))
        last_recall = rec
    if len(curve) >= 2:
        curve[-1] = (curve[-2][0], curve[-1][1])
    return float(
        sum(0.5 * (r0 - r1) * (p0 + p1)
            for (p0, r0), (p1, r1) in zip(curve[:-1], curve[1:])))


def _hungarian(iou: np.ndarray, thr: float):
    """Pairs (pred, gt) of the max-IoU assignment among IoU >= thr."""
    weight = np.where(iou >= thr, iou, 0.0)
    rows, cols = linear_sum_assignment(weight, maximize=True)
    keep = iou[rows, cols] >= thr
    return rows[keep], cols[keep]


def _frame_counts(pred: dict, gt: dict, iou: np.ndarray, thr: float,
                  level: int, cutoffs: np.ndarray) -> np.ndarray:
    """(num_cutoffs, 4) TP, FP, FN, sum of heading accuracy of one shard."""
    counts = np.zeros((len(cutoffs), 4))
    for c, cutoff in enumerate(cutoffs):
        sel = np.flatnonzero(pred['score'] >= cutoff)
        rows, cols = _hungarian(iou[sel], thr) if len(sel) and len(
            gt['level']) else (np.zeros(0, int), np.zeros(0, int))
        acc = heading_accuracy(pred['box'][sel[rows], HEADING],
                               gt['box'][cols, HEADING])
        unmatched = np.ones(len(gt['level']), bool)
        unmatched[cols] = False
        counts[c] = (len(rows), len(sel) - len(rows),
                     np.sum(unmatched & (gt['level'] <= level)), acc.sum())
    return counts


#: Per-object keys of a frame dict (other keys, e.g. ``lidar2cam``, are
#: per frame).
_PER_BOX_KEYS = ('box', 'type', 'score', 'level')


def _subset(objs: dict, mask: np.ndarray) -> dict:
    """Per-object arrays of ``objs`` (``_PER_BOX_KEYS``) where ``mask``."""
    return {k: np.asarray(objs[k])[mask] for k in _PER_BOX_KEYS if k in objs}


def _shards(objs: dict, waymo_type: int) -> Dict[str, np.ndarray]:
    """Masks of the OBJECT_TYPE shard and the RANGE shards of one type."""
    is_type = objs['type'] == waymo_type
    dist = np.linalg.norm(objs['box'][:, :3], axis=1)
    shards = {'': is_type}
    for low, high, name in RANGE_BINS:
        shards[' ' + name] = is_type & (dist >= low) & (dist < high)
    return shards


def _metrics_from_counts(counts: np.ndarray, recall_delta: float):
    """(AP, APH) from summed (num_cutoffs, 4) counts."""
    tp, fp, fn, sum_ha = counts.T
    det = np.maximum(tp + fp, 1)
    prec = np.where(tp + fp > 0, tp / det, 0.0)
    prec_ha = np.where(tp + fp > 0, sum_ha / det, 0.0)
    rec = np.where(tp + fn > 0, tp / np.maximum(tp + fn, 1), 0.0)
    prec = np.where(rec == 0, 1.0, prec)
    prec_ha = np.where(rec == 0, 1.0, prec_ha)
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
    cutoffs = np.asarray(score_cutoffs, np.float64)
    totals = {}
    for pred, gt in zip(preds, gts):
        iou = boxes_iou_3d(pred['box'], gt['box'])
        for wtype, thr in iou_thrs.items():
            pred_shards, gt_shards = _shards(pred, wtype), _shards(gt, wtype)
            for shard, pmask in pred_shards.items():
                gmask = gt_shards[shard]
                sub_iou = iou[pmask][:, gmask]
                for level in LEVELS:
                    key = (wtype, level, shard)
                    totals[key] = totals.get(key, 0) + _frame_counts(
                        _subset(pred, pmask), _subset(gt, gmask), sub_iou,
                        thr, level, cutoffs)
    results = {}
    for (wtype, level, shard), counts in totals.items():
        ap, aph = _metrics_from_counts(counts, recall_delta)
        name = f'{TYPE_NAMES[wtype]}/L{level}'
        results[f'{name} AP3D{shard}'] = ap
        results[f'{name} APH3D{shard}'] = aph
    return results


def camera_to_waymo_boxes(boxes_cam: np.ndarray,
                          lidar2cam: np.ndarray) -> np.ndarray:
    """Camera boxes (bottom centre, x, y, z, l, h, w, ry) -> Waymo boxes.

    Args:
        boxes_cam (np.ndarray): (N, 7) mmdet3d camera boxes.
        lidar2cam (np.ndarray): (4, 4) LiDAR (vehicle) to camera.

    Returns:
        np.ndarray: (N, 7) (cx, cy, cz, l, w, h, heading), vehicle frame.
    """
    boxes = CameraInstance3DBoxes(
        torch.as_tensor(np.asarray(boxes_cam, np.float32).reshape(-1, 7)))
    lidar = boxes.convert_to(Box3DMode.LIDAR,
                             np.linalg.inv(np.asarray(lidar2cam)))
    out = lidar.tensor.numpy().astype(np.float64)
    out[:, CZ] += out[:, HGT] / 2  # bottom centre -> gravity centre
    return out


@METRICS.register_module()
class WaymoMonoMetric(BaseMetric):
    """Waymo AP3D / APH3D of front-camera predictions, on the CPU.

    The ground truths are the ``cam_instances[cam_key]`` of ``ann_file``
    (``sample_idx`` is the position in ``ann_file``'s data list after
    ``load_interval``, as mmengine numbers samples), their levels from the
    matched LiDAR point counts (:func:`waymo_cam_instances`). Boxes are
    compared in the vehicle frame. The keys are ``'<Type>/L<level>
    AP3D@<iou>'`` / ``APH3D@<iou>``, plus the range bins
    ``' [0, 30)'``, ``' [30, 50)'``, ``' [50, +inf)'``.

    Args:
        ann_file (str): Waymo info pkl (mmdet3d v1.4).
        cam_key (str): Camera. Defaults to 'CAM_FRONT'.
        cam_sync_instances (bool): Match point counts against
            ``cam_sync_instances``. Defaults to False.
        load_interval (int): As the dataset's. Defaults to 1.
        vehicle_iou_thrs (Sequence[float]): Vehicle IoU thresholds, one
            evaluation each. Defaults to (0.7, ).
        other_iou_thr (float): Pedestrian / cyclist threshold. Defaults
            to 0.5.
        classes (Sequence[str], optional): Class names of the predicted
            labels; defaults to ``dataset_meta['classes']``.
        waymo_venv_python (str, optional): Python of a venv with
            ``waymo-open-dataset``; if given, the official ops compute the
            metrics instead (keys prefixed with ``'official/'``).
        backend_args (dict, optional): File backend arguments.
        **kwargs: ``BaseMetric`` arguments.
    """

    default_prefix = 'Waymo metric'

    def __init__(self,
                 ann_file: str,
                 cam_key: str = 'CAM_FRONT',
                 cam_sync_instances: bool = False,
                 load_interval: int = 1,
                 vehicle_iou_thrs: Sequence[float] = (0.7, ),
                 other_iou_thr: float = 0.5,
                 classes: Optional[Sequence[str]] = None,
                 waymo_venv_python: Optional[str] = None,
                 backend_args: Optional[dict] = None,
                 **kwargs) -> None:
        super().__init__(**kwargs)
        self.ann_file = ann_file
        self.cam_key = cam_key
        self.cam_sync_instances = cam_sync_instances
        self.load_interval = load_interval
        self.vehicle_iou_thrs = tuple(vehicle_iou_thrs)
        self.other_iou_thr = other_iou_thr
        self.classes = None if classes is None else list(classes)
        self.waymo_venv_python = waymo_venv_python
        self.backend_args = backend_args

    def process(self, data_batch: dict, data_samples: Sequence) -> None:
        """Keep camera boxes, scores, labels and ``sample_idx``.

        Args:
            data_batch (dict): Unused.
            data_samples (Sequence): Outputs of the model (dicts or
                ``Det3DDataSample``).
        """
        for sample in data_samples:
            if not isinstance(sample, dict):
                sample = sample.to_dict()
            pred = sample['pred_instances_3d']
            boxes = pred['bboxes_3d']
            boxes = boxes.tensor if hasattr(boxes, 'tensor') else boxes
            self.results.append(
                dict(
                    sample_idx=int(sample['sample_idx']),
                    boxes=np.asarray(torch.as_tensor(boxes).cpu().numpy(),
                                     np.float64).reshape(-1, 7),
                    scores=torch.as_tensor(
                        pred['scores_3d']).cpu().numpy().astype(np.float64),
                    labels=torch.as_tensor(
                        pred['labels_3d']).cpu().numpy().astype(np.int64)))

    def _class_names(self) -> List[str]:
        """Class names of the predicted labels."""
        if self.classes is not None:
            return self.classes
        return list((self.dataset_meta or {}).get('classes',
                                                  list(WAYMO_TYPES)))

    def load_ground_truths(self) -> List[dict]:
        """Waymo-frame GT per sample position (``box``, ``type``, ...)."""
        infos = load(self.ann_file, backend_args=self.backend_args)
        infos = infos['data_list'][::self.load_interval]
        info_classes = list(WAYMO_TYPES)  # WaymoDataset.METAINFO order
        gts = []
        for info in infos:
            rows = waymo_cam_instances(info, self.cam_key,
                                       self.cam_sync_instances)
            rows = [r for r in rows if r['bbox_label_3d'] >= 0]
            lidar2cam = info['images'][self.cam_key]['lidar2cam']
            gts.append(
                dict(
                    box=camera_to_waymo_boxes(
                        [r['bbox_3d'] for r in rows], lidar2cam),
                    type=np.array([
                        WAYMO_TYPES[info_classes[r['bbox_label_3d']]]
                        for r in rows
                    ], np.int64),
                    level=np.array([r['difficulty'] for r in rows],
                                   np.int64),
                    lidar2cam=np.asarray(lidar2cam, np.float64)))
        return gts

    def _predictions(self, results: List[dict], gts: List[dict]):
        """Waymo-frame predictions, in the order of ``gts``."""
        names = self._class_names()
        label_types = np.array(
            [WAYMO_TYPES.get(name, 0) for name in names], np.int64)
        preds = [
            dict(box=np.zeros((0, 7)), type=np.zeros(0, np.int64),
                 score=np.zeros(0)) for _ in gts
        ]
        for res in results:
            gt = gts[res['sample_idx']]
            preds[res['sample_idx']] = dict(
                box=camera_to_waymo_boxes(res['boxes'], gt['lidar2cam']),
                type=label_types[res['labels']],
                score=res['scores'])
        return preds

    def compute_metrics(self, results: List[dict]) -> Dict[str, float]:
        """AP3D / APH3D for every vehicle IoU threshold.

        Args:
            results (list[dict]): Collected by :meth:`process`.

        Returns:
            dict[str, float]: The metrics.
        """
        gts = self.load_ground_truths()
        preds = self._predictions(results, gts)
        metrics = {}
        for thr in self.vehicle_iou_thrs:
            iou_thrs = {1: thr, 2: self.other_iou_thr, 4: self.other_iou_thr}
            if self.waymo_venv_python:
                out = official_waymo_metrics(preds, gts, iou_thrs,
                                             self.waymo_venv_python)
            else:
                out = waymo_detection_metrics(preds, gts, iou_thrs)
            for key, value in out.items():
                if not key.startswith('Vehicle'):
                    key_thr = self.other_iou_thr
                else:
                    key_thr = thr
                base, _, shard = key.partition(' [')
                shard = f' [{shard}' if shard else ''
                metrics[f'{base}@{key_thr}{shard}'] = value
        MMLogger.get_current_instance().info(
            '\n'.join(f'{k}: {v:.4f}' for k, v in metrics.items()))
        return metrics


#: Script run by the side venv's python: npz in, JSON out.
_OFFICIAL_SCRIPT = r'''
import json, sys
import numpy as np, tensorflow as tf
from google.protobuf import text_format
from waymo_open_dataset.protos import metrics_pb2
from waymo_open_dataset.metrics.ops import py_metrics_ops
from waymo_open_dataset.metrics.python import config_util_py
d = np.load(sys.argv[1])
cfg = metrics_pb2.Config()
text_format.Parse("""
breakdown_generator_ids: OBJECT_TYPE
difficulties { levels: LEVEL_1 levels: LEVEL_2 }
breakdown_generator_ids: RANGE
difficulties { levels: LEVEL_1 levels: LEVEL_2 }
matcher_type: TYPE_HUNGARIAN
box_type: TYPE_3D
""", cfg)
for thr in d['iou_thrs']:
    cfg.iou_thresholds.append(float(thr))
for c in d['cutoffs']:
    cfg.score_cutoffs.append(float(c))
n_pd = len(d['pd_type'])
out = py_metrics_ops.detection_metrics(
    prediction_bbox=tf.constant(d['pd_box'], tf.float32),
    prediction_type=tf.constant(d['pd_type'], tf.uint8),
    prediction_score=tf.constant(d['pd_score'], tf.float32),
    prediction_frame_id=tf.constant(d['pd_frame'], tf.int64),
    prediction_overlap_nlz=tf.constant(np.zeros(n_pd, bool)),
    ground_truth_bbox=tf.constant(d['gt_box'], tf.float32),
    ground_truth_type=tf.constant(d['gt_type'], tf.uint8),
    ground_truth_frame_id=tf.constant(d['gt_frame'], tf.int64),
    ground_truth_difficulty=tf.constant(d['gt_level'], tf.uint8),
    config=cfg.SerializeToString())
names = config_util_py.get_breakdown_names_from_config(cfg)
json.dump({n: [float(a), float(h)] for n, a, h in zip(
    names, out.average_precision.numpy(),
    out.average_precision_ha_weighted.numpy())}, open(sys.argv[2], 'w'))
'''
#: Official breakdown name parts -> our key parts.
_OFFICIAL_TYPES = {'VEHICLE': 1, 'PEDESTRIAN': 2, 'CYCLIST': 4}
#: Official ``Label.Type`` count (thresholds are indexed by type).
_NUM_OFFICIAL_TYPES = 5


def _concat(objs: List[dict], key: str, shape: tuple, dtype) -> np.ndarray:
    """Concatenate ``objs[i][key]`` (empty-safe)."""
    arrays = [np.asarray(o[key], dtype).reshape((-1, ) + shape) for o in objs]
    return np.concatenate(arrays) if arrays else np.zeros((0, ) + shape,
                                                          dtype)


def official_waymo_metrics(preds: List[dict], gts: List[dict],
                           iou_thrs: Dict[int, float],
                           python: str) -> Dict[str, float]:
    """The same metrics from the official ops, in a subprocess.

    Args:
        preds (list[dict]): As for :func:`waymo_detection_metrics`.
        gts (list[dict]): As for :func:`waymo_detection_metrics`.
        iou_thrs (dict[int, float]): IoU threshold per Waymo type.
        python (str): Python of a venv with ``waymo-open-dataset``.

    Returns:
        dict[str, float]: Keys as :func:`waymo_detection_metrics`.
    """
    thrs = np.zeros(_NUM_OFFICIAL_TYPES)
    for wtype, thr in iou_thrs.items():
        thrs[wtype] = thr
    frames = lambda objs, k: np.concatenate(  # noqa: E731
        [np.full(len(o[k]), i, np.int64) for i, o in enumerate(objs)]
        or [np.zeros(0, np.int64)])
    with tempfile.TemporaryDirectory() as tmp:
        npz, out = osp.join(tmp, 'in.npz'), osp.join(tmp, 'out.json')
        script = osp.join(tmp, 'official.py')
        with open(script, 'w') as f:
            f.write(_OFFICIAL_SCRIPT)
        np.savez(
            npz, pd_box=_concat(preds, 'box', (7, ), np.float32),
            pd_type=_concat(preds, 'type', (), np.uint8),
            pd_score=_concat(preds, 'score', (), np.float32),
            pd_frame=frames(preds, 'score'),
            gt_box=_concat(gts, 'box', (7, ), np.float32),
            gt_type=_concat(gts, 'type', (), np.uint8),
            gt_level=_concat(gts, 'level', (), np.uint8),
            gt_frame=frames(gts, 'level'), iou_thrs=thrs,
            cutoffs=np.asarray(SCORE_CUTOFFS))
        subprocess.run([python, script, npz, out], check=True,
                       capture_output=True)
        with open(out) as f:
            raw = json.load(f)
    return _rename_official(raw, iou_thrs)


def _rename_official(raw: Dict[str, list],
                     iou_thrs: Dict[int, float]) -> Dict[str, float]:
    """Official breakdown names -> our keys (types in ``iou_thrs``)."""
    results = {}
    for name, (ap, aph) in raw.items():
        parts = name.replace('TYPE_', '').split('_')
        wtype = _OFFICIAL_TYPES.get(parts[1])
        if wtype not in iou_thrs:
            continue
        level = name.rsplit('_', 1)[-1]
        shard = name[name.index('['):name.rindex(')') + 1] if '[' in name \
            else ''
        shard = f' {shard}' if shard else ''
        base = f'{TYPE_NAMES[wtype]}/L{level}'
        results[f'{base} AP3D{shard}'] = ap
        results[f'{base} APH3D{shard}'] = aph
    return results
