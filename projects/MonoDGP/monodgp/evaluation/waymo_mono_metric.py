# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Waymo 3D detection AP / APH of front-camera predictions, on the CPU.

:class:`MonoDGPWaymoMetric` moves the camera boxes of the predictions and of
mmdet3d's ``cam_instances`` to the vehicle frame and computes the official
Waymo detection metric with :mod:`.waymo_detection_eval` (numpy, no
TensorFlow; the same numbers as the official op), or, given
``waymo_venv_python``, with the official op itself
(:mod:`.waymo_official_op`).

Ground truth, compared with the official tool
(``compute_detection_metrics_main.cc``):

- boxes and headings: the camera boxes of ``cam_instances`` moved to the
  vehicle frame; the heading is the exact inverse of mmdet3d's
  camera-rotation yaw conversion (``correct_yaw``, which its converter
  used to make ``cam_instances``), so it is the LiDAR label's heading up
  to float32 rounding (the simple ``-ry - pi / 2`` rule is about 3 mrad
  off on mmdet3d's fixture);
- level: LEVEL_2 iff the matched LiDAR box has at most 5 points
  (:func:`lidar_point_counts`). The official tool uses the annotator's
  ``detection_difficulty_level`` where set; mmdet3d's infos do not keep
  it, so this is the point-count rule only. A ground truth whose LiDAR box
  is not found (count unknown) is LEVEL_1; the metric logs how many;
- the official tool drops ground truths without LiDAR points; so does
  this metric (mmdet3d's converter already filters them).
"""
from typing import Dict, List, Optional, Sequence

import numpy as np
import torch
from mmengine.evaluator import BaseMetric
from mmengine.fileio import load
from mmengine.logging import MMLogger

from mmdet3d.registry import METRICS

from ..datasets.monodgp_waymo_dataset import (MATCH_FALLBACK, MATCH_NONE,
                                              difficulty_from_num_pts,
                                              lidar_point_counts)
from .waymo_box_iou import (CX, CY, CZ, HEADING, HGT, LEN, WID, bev_corners,
                            bev_intersection, boxes_iou_3d)
from .waymo_detection_eval import (DEFAULT_IOU_THRS, RANGE_BINS,
                                   SCORE_CUTOFFS, TYPE_NAMES, WAYMO_TYPES,
                                   WaymoDetectionEval, heading_accuracy,
                                   mean_average_precision,
                                   waymo_detection_metrics)
from .waymo_official_op import official_waymo_metrics, run_official_op

__all__ = [
    'MonoDGPWaymoMetric', 'waymo_detection_metrics', 'official_waymo_metrics',
    'boxes_iou_3d', 'bev_corners', 'bev_intersection',
    'mean_average_precision', 'heading_accuracy', 'camera_to_waymo_boxes',
    'metric_key',
    'WAYMO_TYPES', 'RANGE_BINS', 'TYPE_NAMES', 'DEFAULT_IOU_THRS',
    'SCORE_CUTOFFS', 'CX', 'CY', 'CZ', 'LEN', 'WID', 'HGT', 'HEADING'
]

#: Layout of an mmdet3d camera box (bottom centre).
CAM_X, CAM_Y, CAM_Z, CAM_L, CAM_H, CAM_W, CAM_RY = range(7)


def _lidar_headings(rotation: np.ndarray, ry: np.ndarray) -> np.ndarray:
    """LiDAR headings whose camera yaw (mmdet3d ``correct_yaw``) is ``ry``.

    mmdet3d's LiDAR -> camera yaw rotates the heading vector u = (cos,
    sin, 0) by the LiDAR -> camera rotation R and takes ``ry = atan2(-v_z,
    v_x)`` of v = R u. Inverting: u is orthogonal (in the LiDAR xy plane)
    to ``m = sin(ry) R[0, :2] + cos(ry) R[2, :2]``, on the side where
    ``v_x cos(ry) - v_z sin(ry) > 0``.

    Args:
        rotation (np.ndarray): (N, 3, 3) LiDAR -> camera rotations.
        ry (np.ndarray): (N, ) camera yaws.

    Returns:
        np.ndarray: (N, ) headings (rad, CCW from +x).
    """
    sin, cos = np.sin(ry), np.cos(ry)
    normal = sin[:, None] * rotation[:, 0, :2] + cos[:, None] * rotation[:,
                                                                         2, :2]
    heading = np.stack([-normal[:, 1], normal[:, 0]], -1)
    cam = np.einsum('nij,nj->ni', rotation[:, :, :2], heading)
    flip = cam[:, 0] * cos - cam[:, 2] * sin < 0
    heading[flip] *= -1
    return np.arctan2(heading[:, 1], heading[:, 0])


def camera_to_waymo_boxes(boxes_cam: np.ndarray,
                          lidar2cam: np.ndarray,
                          frame: Optional[np.ndarray] = None) -> np.ndarray:
    """Camera boxes (bottom centre, x, y, z, l, h, w, ry) -> Waymo boxes.

    Centres move with the inverse of ``lidar2cam``; headings are the exact
    inverse of mmdet3d's ``correct_yaw`` conversion (see the module doc).

    Args:
        boxes_cam (np.ndarray): (N, 7) mmdet3d camera boxes.
        lidar2cam (np.ndarray): (4, 4) LiDAR (vehicle) to camera, or
            (F, 4, 4) with ``frame``.
        frame (np.ndarray, optional): (N, ) index into ``lidar2cam`` of
            each box.

    Returns:
        np.ndarray: (N, 7) float64 (cx, cy, cz, l, w, h, heading), vehicle
        frame, gravity centre.
    """
    boxes = np.asarray(boxes_cam, np.float64).reshape(-1, 7)
    lidar2cam = np.asarray(lidar2cam, np.float64).reshape(-1, 4, 4)
    frame = np.zeros(len(boxes), np.int64) if frame is None else frame
    cam2lidar = np.linalg.inv(lidar2cam) if len(lidar2cam) else lidar2cam
    out = np.empty((len(boxes), 7))
    out[:, :3] = np.einsum('nij,nj->ni', cam2lidar[frame, :3, :3],
                           boxes[:, :3]) + cam2lidar[frame, :3, 3]
    out[:, [LEN, WID, HGT]] = boxes[:, [CAM_L, CAM_W, CAM_H]]
    out[:, HEADING] = _lidar_headings(lidar2cam[frame, :3, :3],
                                      boxes[:, CAM_RY])
    out[:, CZ] += out[:, HGT] / 2  # bottom centre -> gravity centre
    return out


def metric_key(key: str, vehicle_thr: float, other_thr: float) -> str:
    """The metric's name of a protocol key: the IoU threshold added.

    Args:
        key (str): e.g. ``'Vehicle/L1 AP3D [30, 50)'``.
        vehicle_thr (float): Vehicle threshold.
        other_thr (float): Pedestrian / cyclist threshold.

    Returns:
        str: e.g. ``'Vehicle/L1 AP3D@0.7 [30, 50)'``.
    """
    thr = vehicle_thr if key.startswith('Vehicle') else other_thr
    base, _, shard = key.partition(' [')
    return f'{base}@{thr}' + (f' [{shard}' if shard else '')


def _split(arrays: Dict[str, np.ndarray], sizes: Sequence[int]) -> List[dict]:
    """Per-frame dicts of the rows of ``arrays`` (``sizes`` rows each)."""
    bounds = np.cumsum(sizes)[:-1]
    parts = {k: np.split(v, bounds) for k, v in arrays.items()}
    return [{k: parts[k][i] for k in arrays} for i in range(len(sizes))]


@METRICS.register_module()
class MonoDGPWaymoMetric(BaseMetric):
    """Waymo AP3D / APH3D of front-camera predictions, on the CPU.

    The ground truths are the ``cam_instances[cam_key]`` of ``ann_file``
    (``sample_idx`` is the position in ``ann_file``'s data list after
    ``load_interval``, as mmengine numbers samples), their levels from the
    matched LiDAR point counts (see the module doc). Boxes are compared in
    the vehicle frame. The keys are ``'<Type>/L<level> AP3D@<iou>'`` /
    ``APH3D@<iou>``, plus the range bins ``' [0, 30)'``, ``' [30, 50)'``,
    ``' [50, +inf)'``.

    Args:
        ann_file (str): Waymo info pkl (mmdet3d v1.4).
        cam_key (str): Camera. Defaults to 'CAM_FRONT'.
        cam_sync_instances (bool): Match point counts against
            ``cam_sync_instances`` first. Defaults to False.
        load_interval (int): As the dataset's. Defaults to 1.
        vehicle_iou_thrs (Sequence[float]): Vehicle IoU thresholds, one
            evaluation each. Defaults to (0.7, ).
        other_iou_thr (float): Pedestrian / cyclist threshold. Defaults
            to 0.5.
        classes (Sequence[str], optional): Class names of the predicted
            labels; defaults to ``dataset_meta['classes']``.
        waymo_venv_python (str, optional): Python of a venv with
            ``waymo-open-dataset``; if given, the official op computes the
            metrics instead.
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
        #: Ground truths by LiDAR match (set by load_ground_truths).
        self.match_counts: Dict[str, int] = {}
        self._gts: Optional[List[dict]] = None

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
        """Waymo-frame GT per sample position (``box``, ``type``, ...).

        Also sets :attr:`match_counts`: ``'total'`` ground truths kept,
        ``'unmatched'`` without a LiDAR box (LEVEL_1 by default),
        ``'fallback'`` matched in ``instances`` only (with
        ``cam_sync_instances``: the camera-synced box missed the match),
        ``'no_points'`` dropped for having no LiDAR point.

        Returns:
            list[dict]: Per frame ``box`` (M, 7), ``type`` (M, ),
            ``level`` (M, ), ``lidar2cam`` (4, 4).
        """
        infos = load(self.ann_file, backend_args=self.backend_args)
        infos = infos['data_list'][::self.load_interval]
        info_classes = list(WAYMO_TYPES)  # WaymoDataset.METAINFO order
        cam_boxes, labels, num_pts, sources, lidar2cams = [], [], [], [], []
        for info in infos:
            rows = info.get('cam_instances', {}).get(self.cam_key, [])
            pts, source = lidar_point_counts(info, self.cam_key,
                                             self.cam_sync_instances)
            label = np.array([r['bbox_label_3d'] for r in rows], np.int64)
            keep = label >= 0
            cam_boxes.append(
                np.array([r['bbox_3d'] for r in rows],
                         np.float64).reshape(-1, 7)[keep])
            labels.append(label[keep])
            num_pts.append(pts[keep])
            sources.append(source[keep])
            lidar2cams.append(info['images'][self.cam_key]['lidar2cam'])
        del infos
        sizes = [len(label) for label in labels]
        num_pts = np.concatenate(num_pts + [np.zeros(0, np.int64)])
        sources = np.concatenate(sources + [np.zeros(0, np.int64)])
        lidar2cams = np.asarray(lidar2cams, np.float64).reshape(-1, 4, 4)
        type_map = np.array([WAYMO_TYPES[name] for name in info_classes])
        arrays = dict(
            box=camera_to_waymo_boxes(
                np.concatenate(cam_boxes + [np.zeros((0, 7))]), lidar2cams,
                np.repeat(np.arange(len(sizes)), sizes)),
            type=type_map[np.concatenate(labels + [np.zeros(0, np.int64)])],
            level=difficulty_from_num_pts(num_pts))
        has_points = num_pts != 0
        self.match_counts = dict(
            total=int(has_points.sum()),
            unmatched=int((sources == MATCH_NONE).sum()),
            fallback=int((sources == MATCH_FALLBACK).sum()),
            no_points=int((~has_points).sum()))
        gts = _split(arrays, sizes)
        for gt, keep, lidar2cam in zip(gts, np.split(has_points,
                                                     np.cumsum(sizes)[:-1]),
                                       lidar2cams):
            for key in arrays:
                gt[key] = gt[key][keep]
            gt['lidar2cam'] = lidar2cam
        return gts

    def _predictions(self, results: List[dict], gts: List[dict]):
        """Waymo-frame predictions, in the order of ``gts``."""
        names = self._class_names()
        label_types = np.array(
            [WAYMO_TYPES.get(name, 0) for name in names], np.int64)
        by_frame = {res['sample_idx']: res for res in results}
        results = [by_frame[i] for i in sorted(by_frame)]
        sizes = np.zeros(len(gts), np.int64)
        for res in results:
            sizes[res['sample_idx']] = len(res['scores'])
        lidar2cams = np.asarray([gt['lidar2cam'] for gt in gts],
                                np.float64).reshape(-1, 4, 4)

        def cat(key: str, shape: tuple) -> np.ndarray:
            return np.concatenate([np.reshape(r[key], shape) for r in results]
                                  + [np.zeros((0, ) + shape[1:])])

        arrays = dict(
            box=camera_to_waymo_boxes(cat('boxes', (-1, 7)), lidar2cams,
                                      np.repeat(np.arange(len(gts)), sizes)),
            type=label_types[cat('labels', (-1, )).astype(np.int64)],
            score=cat('scores', (-1, )))
        return _split(arrays, sizes)

    def waymo_frames(self, results: List[dict]):
        """The Waymo-frame predictions and ground truths to compare.

        The ground truths are read once (:meth:`load_ground_truths`) and
        kept for later evaluations.

        Args:
            results (list[dict]): Collected by :meth:`process`.

        Returns:
            tuple[list[dict], list[dict]]: Per frame the predictions
            (``box``, ``type``, ``score``) and the ground truths.
        """
        if self._gts is None:
            self._gts = self.load_ground_truths()
            self._log_matches()
        return self._predictions(results, self._gts), self._gts

    def _log_matches(self) -> None:
        """Log ground truths whose LiDAR box was missed or fell back."""
        counts = self.match_counts
        logger = MMLogger.get_current_instance()
        if counts.get('unmatched'):
            logger.warning(
                f'{counts["unmatched"]} of {counts["total"]} ground truths '
                'match no LiDAR box: their point count is unknown, their '
                'level LEVEL_1')
        if counts.get('fallback'):
            logger.info(
                f'{counts["fallback"]} of {counts["total"]} ground truths '
                'match no camera-synced box (moving objects); their point '
                'counts come from the LiDAR instances')

    def compute_metrics(self, results: List[dict]) -> Dict[str, float]:
        """AP3D / APH3D for every vehicle IoU threshold.

        Args:
            results (list[dict]): Collected by :meth:`process`.

        Returns:
            dict[str, float]: The metrics.
        """
        preds, gts = self.waymo_frames(results)
        thr_sets = [{1: thr, 2: self.other_iou_thr, 4: self.other_iou_thr}
                    for thr in self.vehicle_iou_thrs]
        if not thr_sets:
            outs = []
        elif self.waymo_venv_python:
            outs = run_official_op(preds, gts, thr_sets,
                                   self.waymo_venv_python)
        else:
            evaluator = WaymoDetectionEval(preds, gts, tuple(thr_sets[0]))
            outs = [evaluator.metrics(thrs) for thrs in thr_sets]
        metrics = {
            metric_key(key, thr, self.other_iou_thr): value
            for thr, out in zip(self.vehicle_iou_thrs, outs)
            for key, value in out.items()
        }
        MMLogger.get_current_instance().info(
            '\n'.join(f'{k}: {v:.4f}' for k, v in metrics.items()))
        return metrics
