# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Synthetic Waymo front-camera evaluation sets (ground truth + detections).

Used to time :class:`MonoDGPWaymoMetric` against the official metric op and to
check that both agree. A set exercises every branch of the protocol: the
three range bins (and objects within centimetres of the 30 / 50 m edges),
LEVEL_2 objects, missed objects, duplicate detections (among them exact
copies turned by pi, whose IoUs tie after the matcher's rounding),
detections turned by pi, of the wrong class, false positives, scores on the
0.01 score-cutoff grid, frames without ground truth and frames without
detections. Boxes are Waymo boxes (cx, cy, cz, l, w, h, heading), vehicle
frame, gravity centre, as :func:`waymo_detection_metrics` takes them.

:func:`synthetic_waymo_infos` turns such a set into what
:class:`MonoDGPWaymoMetric` reads: mmdet3d v1.4 Waymo infos (front-camera
``cam_instances`` plus LiDAR ``instances`` with point counts) and the
collected predictions (camera boxes, scores, labels).
"""
from typing import Dict, List, Optional, Tuple

import numpy as np
import torch
from mmdet3d.structures import Box3DMode, LiDARInstance3DBoxes

__all__ = [
    'synthetic_waymo_frames', 'synthetic_waymo_infos',
    'synthetic_tie_frames', 'official_probe_cases', 'waymo_to_camera_boxes',
    'FRONT_LIDAR2CAM'
]

#: Waymo type -> (mean (l, w, h), std (l, w, h)) of the synthetic boxes.
BOX_SIZES = {
    1: ((4.6, 2.0, 1.7), (0.5, 0.15, 0.2)),
    2: ((0.9, 0.9, 1.75), (0.15, 0.15, 0.1)),
    4: ((1.8, 0.8, 1.7), (0.2, 0.1, 0.1)),
}
TYPE_PROBS = {1: 0.6, 2: 0.25, 4: 0.15}
#: mmdet3d label (``WaymoDataset.METAINFO`` order) of each Waymo type.
TYPE_LABELS = {1: 0, 2: 1, 4: 2}
MAX_RANGE = 80.0
#: Half field of view (rad) of the front camera.
HALF_FOV = np.deg2rad(45.0)
#: The range-bin edges that objects are put next to.
RANGE_EDGES = (30.0, 50.0)
EDGE_OFFSET = 0.05
#: LiDAR -> front camera of mmdet3d's Waymo test fixture.
FRONT_LIDAR2CAM = np.array(
    [[-0.0031420744, -0.9998348951, 0.0178967472, -0.0570549816],
     [-0.0057540922, -0.0178784635, -0.9998236298, 2.1238319874],
     [0.9999784827, -0.0032444997, -0.0056969668, -1.5271381140],
     [0.0, 0.0, 0.0, 1.0]])
#: Probabilities of the special cases.
P_EMPTY_GT = 0.03
P_EMPTY_PRED = 0.03
P_EDGE = 0.15
P_LEVEL_2 = 0.25
P_DETECTED = 0.85
P_FLIP = 0.05
P_WRONG_TYPE = 0.05
P_DUPLICATE = 0.12
P_GRID_SCORE = 0.15
P_CROWD = 0.02


def _random_objects(rng: np.random.Generator,
                    num: int) -> Tuple[np.ndarray, np.ndarray]:
    """Waymo boxes and types of ``num`` objects in the front camera's view.

    Objects do not overlap in BEV (rejection of overlapping circles), a
    share of them sits within ``EDGE_OFFSET`` of a range-bin edge.
    """
    types = rng.choice(list(TYPE_PROBS), num, p=list(TYPE_PROBS.values()))
    boxes = np.zeros((0, 7))
    kept = []
    for wtype in types:
        mean, std = BOX_SIZES[int(wtype)]
        size = np.maximum(rng.normal(mean, std), 0.3)
        for _ in range(10):
            dist = rng.uniform(3.0, MAX_RANGE)
            if rng.random() < P_EDGE:
                dist = rng.choice(RANGE_EDGES) + rng.uniform(
                    -EDGE_OFFSET, EDGE_OFFSET)
            azimuth = rng.uniform(-HALF_FOV, HALF_FOV)
            cz = size[2] / 2 + rng.normal(0.0, 0.1)
            ground = np.sqrt(max(dist**2 - cz**2, 1.0))
            box = np.array([
                ground * np.cos(azimuth), ground * np.sin(azimuth), cz,
                *size, rng.uniform(-np.pi, np.pi)
            ])
            radius = np.hypot(box[3], box[4]) / 2
            gaps = np.hypot(*(boxes[:, :2] - box[:2]).T) - radius - np.hypot(
                boxes[:, 3], boxes[:, 4]) / 2
            if not (gaps < 0).any():
                boxes = np.vstack([boxes, box])
                kept.append(int(wtype))
                break
    return boxes, np.asarray(kept, np.int64)


def _perturb(rng: np.random.Generator, boxes: np.ndarray) -> np.ndarray:
    """Detections near ``boxes``: errors that grow with the range."""
    boxes = boxes.copy()
    dist = np.linalg.norm(boxes[:, :3], axis=1)
    sigma = 0.03 + 0.006 * dist
    boxes[:, :2] += rng.normal(0.0, 1.0, (len(boxes), 2)) * sigma[:, None]
    boxes[:, 2] += rng.normal(0.0, 0.05, len(boxes))
    boxes[:, 3:6] *= 1 + rng.normal(0.0, 0.05, (len(boxes), 3))
    boxes[:, 6] += rng.normal(0.0, 0.1, len(boxes))
    return boxes


def _scores(rng: np.random.Generator, num: int, low: float,
            high: float) -> np.ndarray:
    """Scores, a share exactly on the 0.01 grid (as float32 values)."""
    scores = rng.uniform(low, high, num)
    on_grid = rng.random(num) < P_GRID_SCORE
    scores[on_grid] = rng.integers(int(low * 100), int(high * 100) + 1,
                                   on_grid.sum()) / 100
    return scores.astype(np.float32).astype(np.float64)


def synthetic_waymo_frames(num_frames: int,
                           boxes_per_frame: int = 10,
                           seed: int = 0) -> Tuple[List[dict], List[dict]]:
    """A synthetic evaluation set in the layout of the metric's inputs.

    Args:
        num_frames (int): Number of frames.
        boxes_per_frame (int): Mean number of ground truths per frame; the
            detections are about as many. Defaults to 10.
        seed (int): Random seed. Defaults to 0.

    Returns:
        tuple[list[dict], list[dict]]: Per frame the predictions (``box``
        (N, 7), ``type`` (N, ), ``score`` (N, )) and the ground truths
        (``box`` (M, 7), ``type`` (M, ), ``level`` (M, ), ``num_pts``
        (M, ) LiDAR points, <= 5 for LEVEL_2).
    """
    rng = np.random.default_rng(seed)
    preds, gts = [], []
    for _ in range(num_frames):
        num = 0 if rng.random() < P_EMPTY_GT else rng.poisson(boxes_per_frame)
        box, wtype = _random_objects(rng, num)
        if len(box) and rng.random() < P_CROWD:  # a near-copy: shared match
            copy = box[:1].copy()
            copy[:, 0] += 0.1
            box, wtype = np.vstack([box, copy]), np.r_[wtype, wtype[:1]]
        level = np.where(rng.random(len(box)) < P_LEVEL_2, 2, 1)
        num_pts = np.where(level == 2, rng.integers(1, 6, len(box)),
                           rng.integers(6, 3000, len(box)))
        gts.append(dict(box=box, type=wtype, level=level, num_pts=num_pts))
        if rng.random() < P_EMPTY_PRED:
            preds.append(dict(box=np.zeros((0, 7)), type=np.zeros(0, int),
                              score=np.zeros(0)))
            continue
        hit = rng.random(len(box)) < P_DETECTED
        pbox, ptype = _perturb(rng, box[hit]), wtype[hit].copy()
        pbox[rng.random(len(pbox)) < P_FLIP, 6] += np.pi
        wrong = rng.random(len(pbox)) < P_WRONG_TYPE
        ptype[wrong] = rng.choice(list(TYPE_PROBS), wrong.sum())
        pscore = _scores(rng, len(pbox), 0.3, 1.0)
        dup = rng.random(len(pbox)) < P_DUPLICATE
        exact = rng.random(len(pbox)) < 0.5
        dbox = np.where((dup & exact)[:, None], pbox, _perturb(rng, pbox))
        dbox[dup & exact, 6] += np.pi  # same rectangle, opposite heading
        dscore = np.where(rng.random(len(pbox)) < 0.5, pscore,
                          _scores(rng, len(pbox), 0.05, 1.0))
        num_fp = max(0, boxes_per_frame - int(hit.sum() + dup.sum()))
        fbox, ftype = _random_objects(rng, rng.integers(0, num_fp + 1))
        pbox = np.vstack([pbox, dbox[dup], fbox])
        order = rng.permutation(len(pbox))
        preds.append(
            dict(box=pbox[order],
                 type=np.r_[ptype, ptype[dup], ftype][order],
                 score=np.r_[pscore, dscore[dup],
                             _scores(rng, len(fbox), 0.05, 0.8)][order]))
    return preds, gts


def waymo_to_camera_boxes(boxes: np.ndarray,
                          lidar2cam: np.ndarray) -> np.ndarray:
    """Waymo boxes (gravity centre) -> mmdet3d camera boxes (bottom).

    mmdet3d's conversion with ``correct_yaw`` (as its Waymo converter).

    Args:
        boxes (np.ndarray): (N, 7) Waymo boxes.
        lidar2cam (np.ndarray): (4, 4) LiDAR -> camera.

    Returns:
        np.ndarray: (N, 7) camera boxes (float32 values).
    """
    lidar = np.asarray(boxes, np.float64).reshape(-1, 7).copy()
    lidar[:, 2] -= lidar[:, 5] / 2
    cam = LiDARInstance3DBoxes(torch.as_tensor(lidar)).convert_to(
        Box3DMode.CAM, lidar2cam, correct_yaw=True)
    return cam.tensor.numpy()


def synthetic_waymo_infos(preds: List[dict], gts: List[dict],
                          lidar2cam: np.ndarray = FRONT_LIDAR2CAM
                          ) -> Tuple[Dict[str, list], List[dict]]:
    """Infos and collected results of :func:`synthetic_waymo_frames`.

    Args:
        preds (list[dict]): Per-frame predictions (Waymo boxes).
        gts (list[dict]): Per-frame ground truths (Waymo boxes, ``num_pts``).
        lidar2cam (np.ndarray): (4, 4) LiDAR -> camera of every frame.

    Returns:
        tuple[dict, list[dict]]: The info dict (``metainfo``, ``data_list``)
        and, per frame, what :meth:`MonoDGPWaymoMetric.process` collects
        (``sample_idx``, camera ``boxes``, ``scores``, ``labels``).
    """
    labels = np.zeros(max(TYPE_LABELS) + 1, np.int64)
    for wtype, label in TYPE_LABELS.items():
        labels[wtype] = label
    lidar2cam = np.asarray(lidar2cam, np.float64)
    infos, results = [], []
    for idx, (pred, gt) in enumerate(zip(preds, gts)):
        lidar = np.asarray(gt['box'], np.float64).reshape(-1, 7).copy()
        lidar[:, 2] -= lidar[:, 5] / 2
        gt_labels = labels[np.asarray(gt['type'], np.int64)]
        instances = [
            dict(bbox_3d=box.tolist(), bbox_label_3d=int(label),
                 num_lidar_pts=int(pts))
            for box, label, pts in zip(lidar, gt_labels, gt['num_pts'])
        ]
        cam_instances = [
            dict(bbox_3d=box.tolist(), bbox_label_3d=int(label))
            for box, label in zip(waymo_to_camera_boxes(gt['box'], lidar2cam),
                                  gt_labels)
        ]
        infos.append(
            dict(sample_idx=idx,
                 images=dict(CAM_FRONT=dict(lidar2cam=lidar2cam.tolist())),
                 instances=instances, cam_sync_instances=instances,
                 cam_instances=dict(CAM_FRONT=cam_instances)))
        results.append(
            dict(sample_idx=idx,
                 boxes=waymo_to_camera_boxes(pred['box'], lidar2cam),
                 scores=np.asarray(pred['score'], np.float64),
                 labels=labels[np.asarray(pred['type'], np.int64)]))
    metainfo = dict(classes=list(('Car', 'Pedestrian', 'Cyclist')))
    return dict(metainfo=metainfo, data_list=infos), results


def _frame(boxes, types, scores=None, levels=None) -> dict:
    """A prediction (``scores``) or ground-truth (``levels``) frame."""
    boxes = np.asarray(boxes, np.float32).astype(np.float64).reshape(-1, 7)
    out = dict(box=boxes, type=np.asarray(types, np.int64).reshape(-1))
    if scores is not None:
        out['score'] = np.asarray(scores, np.float32).astype(np.float64)
    if levels is not None:
        out['level'] = np.asarray(levels, np.int64).reshape(-1)
    return out


#: A vehicle ground truth of the probes (l, w, h exact in float32).
_PROBE_CAR = (0.0, 0.0, 1.0, 4.0, 2.0, 1.5, 0.0)
_PROBE_PEDESTRIAN = (0.0, 0.0, 1.0, 0.75, 0.75, 1.75, 0.0)


def _shifted(box: tuple, dx: float = 0.0, z: Optional[float] = None,
             dheading: float = 0.0) -> list:
    """``box`` moved by ``dx`` along x, to height ``z``, turned."""
    out = list(box)
    out[0] += dx
    out[2] = out[2] if z is None else z
    out[6] += dheading
    return out


def official_probe_cases() -> Dict[str, Tuple[List[dict], List[dict],
                                              Dict[int, float]]]:
    """Constructed sets where float64 or scipy semantics differ from the op.

    - ``score_cutoff_float32``: a true positive scored ``float32(0.29)``,
      which is below 0.29 in float64 but equal to the op's float32
      cutoff 0.29, and a false positive scored 0.2895: only the op has a
      cutoff that keeps the first and drops the second;
    - ``iou_threshold_float32``: a vehicle at float64 IoU 0.69999998 and a
      pedestrian at 0.49999999, whose float32 IoUs equal the float32
      thresholds 0.7 and 0.5 (the op matches them);
    - ``matcher_ties``: frame 0, two detections whose IoUs (0.8000001,
      0.8000004) round to the same weight, the lower first and turned by
      pi; frame 1, an exact copy turned by pi before the original; frame
      2, a detection on two identical ground truths (LEVEL_2 first,
      LEVEL_1 second, opposite headings): the matcher's tie-breaking
      decides the true positive.

    Returns:
        dict[str, tuple]: Per case the predictions, ground truths and IoU
        thresholds per Waymo type.
    """
    car, ped = _PROBE_CAR, _PROBE_PEDESTRIAN
    cutoff = ([_frame([_shifted(car, 0.1)] * 2, [1, 1],
                      [np.float32(0.29), 0.2895])],
              [_frame([car], [1], levels=[1])])
    iou = ([_frame([_shifted(car, 0.6086641550064087, 1.0429999828338623),
                    _shifted(ped, 0.24334105849266052, 1.0230000019073486)],
                   [1, 2], [0.9, 0.9])],
           [_frame([car, ped], [1, 2], levels=[1, 1])])
    ties = ([
        _frame([_shifted(car, 0.4444441497325897, dheading=np.pi),
                _shifted(car, 0.4444434940814972)], [1, 1], [0.9, 0.9]),
        _frame([_shifted(car, 0.3, dheading=np.pi), _shifted(car, 0.3)],
               [1, 1], [0.8, 0.8]),
        _frame([_shifted(car, 0.2)], [1], [0.7]),
    ], [
        _frame([car], [1], levels=[1]),
        _frame([car], [1], levels=[1]),
        _frame([car, _shifted(car, dheading=np.pi)], [1, 1], levels=[2, 1]),
    ])
    thrs = {1: 0.7, 2: 0.5, 4: 0.5}
    return dict(score_cutoff_float32=cutoff + (thrs, ),
                iou_threshold_float32=iou + (thrs, ),
                matcher_ties=ties + (thrs, ))


def synthetic_tie_frames(num_frames: int,
                         seed: int = 0) -> Tuple[List[dict], List[dict]]:
    """Vehicle frames full of matching ties.

    Ground truths in a row, some duplicated exactly (same box, heading
    kept or turned by pi, so that a detection has equal IoU with both);
    detections copied from them with shifts of 0, 0.2 or 0.4 m (equal IoUs
    across copies) and headings 0, 0.5 or pi off, scores from three values.

    Args:
        num_frames (int): Number of frames.
        seed (int): Random seed. Defaults to 0.

    Returns:
        tuple[list[dict], list[dict]]: Predictions and ground truths, as
        :func:`synthetic_waymo_frames`.
    """
    rng = np.random.default_rng(seed)
    preds, gts = [], []
    for _ in range(num_frames):
        base = [_shifted(_PROBE_CAR, 10.0 + 8 * i)
                for i in range(rng.integers(1, 4))]
        boxes = list(base)
        for box in base:
            if rng.random() < 0.5:
                boxes.append(_shifted(box, dheading=np.pi * rng.integers(2)))
        boxes = [boxes[i] for i in rng.permutation(len(boxes))]
        gts.append(_frame(boxes, np.ones(len(boxes)),
                          levels=rng.integers(1, 3, len(boxes))))
        dets = [
            _shifted(box, rng.choice([0.0, 0.2, 0.4]),
                     dheading=rng.choice([0.0, 0.5, np.pi])) for box in base
            for _ in range(rng.integers(0, 4))
        ]
        preds.append(_frame(dets, np.ones(len(dets)),
                            rng.choice([0.3, 0.5, 0.8], len(dets))))
    return preds, gts
