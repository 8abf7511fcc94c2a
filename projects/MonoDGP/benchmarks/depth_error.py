# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""How much Car AP a given depth error costs, on a converted val split.

Every labelled Car of the split is taken as a prediction, moved along its
viewing ray by a factor ``exp(sigma * N(0, 1))`` (a relative depth error
only: its projected centre, 2D box, dimensions and yaw stay exact), given
a random score and evaluated as mmdet3d's ``KittiMetric`` does
(:func:`depth_error_ap`): the depth precision a detector needs for a target
AP. A model's own error to compare with is the standard deviation of
``log(z_pred / z_gt)`` over its matched cars.
"""
from typing import Dict, List, Sequence

import numpy as np

from projects.MonoDGP.monodgp.kitti_io import MONO3D_CLASSES

__all__ = ['CLASSES', 'PREFIX', 'COLUMNS', 'move_along_rays',
           'instances_as_result', 'noisy_car_predictions', 'depth_error_ap',
           'format_table']

CLASSES = list(MONO3D_CLASSES)  # mmdet3d's KITTI order
#: ``KittiMetric`` key prefix of the Car APs
PREFIX = 'pred_instances_3d/KITTI/Car_'
#: (column title, key suffix) of the APs :func:`depth_error_ap` returns
COLUMNS = (('BEV AP40 @0.5', 'BEV_AP40_moderate_loose'),
           ('3D AP40 @0.5', '3D_AP40_moderate_loose'),
           ('BEV AP40 @0.7', 'BEV_AP40_moderate_strict'),
           ('3D AP40 @0.7', '3D_AP40_moderate_strict'))


def move_along_rays(boxes: np.ndarray, factors: np.ndarray) -> np.ndarray:
    """Scales the distance of camera boxes from the camera, keeping where
    their gravity centres project.

    Args:
        boxes (np.ndarray): KITTI camera boxes (x, y, z of the bottom
            centre, l, h, w, ry), shape (N, 7).
        factors (np.ndarray): Depth factors, shape (N,).

    Returns:
        np.ndarray: The moved boxes, shape (N, 7).
    """
    moved = boxes.copy()
    half_height = np.stack(
        [np.zeros(len(boxes)), boxes[:, 4] / 2, np.zeros(len(boxes))], 1)
    gravity = boxes[:, :3] - half_height  # camera y points down
    moved[:, :3] = gravity * factors[:, None] + half_height
    return moved


def instances_as_result(instances: Sequence[dict], boxes_3d: np.ndarray,
                        scores: np.ndarray, sample_idx: int) -> dict:
    """One frame's ``KittiMetric`` input made of labelled instances.

    Args:
        instances (Sequence[dict]): mmdet3d info ``instances`` entries,
            whose ``bbox``, ``bbox_label`` and ``alpha`` become the 2D
            boxes, labels and predicted alphas.
        boxes_3d (np.ndarray): Their (possibly altered) camera boxes,
            shape (N, 7).
        scores (np.ndarray): Their scores, shape (N,).
        sample_idx (int): Position of the frame in the info file.

    Returns:
        dict: ``pred_instances_3d``, ``pred_instances`` and ``sample_idx``.
    """
    import torch
    from mmdet3d.structures import CameraInstance3DBoxes
    from mmengine.structures import InstanceData
    labels = torch.tensor([i['bbox_label'] for i in instances],
                          dtype=torch.long)
    scores = torch.as_tensor(scores, dtype=torch.float32)
    bboxes = torch.tensor([i['bbox'] for i in instances],
                          dtype=torch.float32).reshape(-1, 4)
    boxes_3d = torch.as_tensor(boxes_3d, dtype=torch.float32).reshape(-1, 7)
    alphas = torch.tensor([i['alpha'] for i in instances],
                          dtype=torch.float32)
    return dict(
        pred_instances_3d=InstanceData(
            bboxes_3d=CameraInstance3DBoxes(boxes_3d),
            scores_3d=scores,
            labels_3d=labels,
            alphas=alphas),
        pred_instances=InstanceData(
            bboxes=bboxes, scores=scores, labels=labels),
        sample_idx=sample_idx)


def noisy_car_predictions(infos: Sequence[dict], sigma: float,
                          rng: np.random.Generator) -> List[dict]:
    """``KittiMetric`` inputs: each frame's Cars with a depth error.

    Args:
        infos (Sequence[dict]): mmdet3d KITTI ``data_list`` entries.
        sigma (float): Standard deviation of the log depth factor.
        rng (np.random.Generator): Source of the errors and scores.

    Returns:
        list[dict]: One result dict per frame.
    """
    car = CLASSES.index('Car')
    results = []
    for idx, info in enumerate(infos):
        cars = [i for i in info['instances'] if i['bbox_label'] == car]
        boxes = np.array([i['bbox_3d'] for i in cars],
                         np.float64).reshape(-1, 7)
        boxes = move_along_rays(
            boxes, np.exp(sigma * rng.standard_normal(len(boxes))))
        scores = rng.uniform(0.1, 1.0, len(boxes))
        results.append(instances_as_result(cars, boxes, scores, idx))
    return results


def depth_error_ap(ann_file: str, sigmas: Sequence[float],
                   seeds: int) -> Dict[float, Dict[str, float]]:
    """Car AP40 moderate per sigma, averaged over ``seeds`` draws.

    Returns:
        dict: ``{sigma: {metric key suffix: AP}}`` with the suffixes of
        :data:`COLUMNS`.
    """
    from mmengine.fileio import load

    from projects.MonoDGP.monodgp.evaluation import MonoDGPKittiMetric
    infos = load(ann_file)['data_list']
    # mmdet3d's KittiMetric scoring, with the CPU rotated IoU
    metric = MonoDGPKittiMetric(
        ann_file=ann_file, metric='bbox', protocol='mmdet3d')
    metric.dataset_meta = dict(classes=CLASSES)
    table = {}
    for sigma in sigmas:
        runs = []
        for seed in range(seeds):
            res = metric.compute_metrics(
                noisy_car_predictions(infos, sigma,
                                      np.random.default_rng(seed)))
            runs.append([res[PREFIX + key] for _, key in COLUMNS])
        table[sigma] = dict(
            zip([key for _, key in COLUMNS], np.mean(runs, 0).tolist()))
    return table


def format_table(table: Dict[float, Dict[str, float]]) -> str:
    """Markdown table of :func:`depth_error_ap`'s result, one row per
    sigma."""
    head = '| depth error (sd of log z) | ' + ' | '.join(
        name for name, _ in COLUMNS) + ' |'
    rows = [head, '|' + '---|' * (len(COLUMNS) + 1)]
    for sigma, values in table.items():
        rows.append(f'| {sigma:g} | ' + ' | '.join(
            f'{values[key]:.2f}' for _, key in COLUMNS) + ' |')
    return '\n'.join(rows)
