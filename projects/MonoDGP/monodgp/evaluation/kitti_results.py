# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""KITTI result files: the line of each scoring protocol, their writing
(``MonoDGPKittiMetric``'s submission files, ``tools/infer.py``'s txt) and
the lines of one predicted sample.

- ``'official'`` (:data:`OFFICIAL_PROTOCOL`): the official MonoDGP result
  line, ``Class 0.0 0 alpha x1 y1 x2 y2 h w l x y z ry score`` with 2
  decimals, the network's alpha and 2D box (``official_results.py``);
- ``'mmdet3d'`` (:data:`MMDET3D_PROTOCOL`): mmdet3d's ``KittiMetric``
  line, :data:`KITTI_LINE`, 4 decimals.
"""
import os
import os.path as osp
from typing import List, Optional, Sequence, Tuple

import numpy as np
from mmdet3d.structures import Det3DDataSample
from mmengine.config import Config

from ..angles import wrap_angle
from ..kitti_io import MONO3D_CLASSES
from .official_results import OFFICIAL_KITTI_LINE, official_kitti_anno

__all__ = [
    'KITTI_LINE', 'OFFICIAL_PROTOCOL', 'MMDET3D_PROTOCOL', 'PROTOCOLS',
    'format_kitti_lines', 'write_kitti_lines', 'write_kitti_result',
    'kitti_result_lines', 'result_protocol'
]

#: KITTI result line of mmdet3d's writer: type, truncation, occlusion (both
#: -1 for results), alpha, 2D box, h w l, x y z (bottom centre), ry, score.
KITTI_LINE = ('{name} -1 -1 {alpha:.4f} {x1:.4f} {y1:.4f} {x2:.4f} '
              '{y2:.4f} {h:.4f} {w:.4f} {l:.4f} {x:.4f} {y:.4f} {z:.4f} '
              '{ry:.4f} {score:.4f}')
#: Scoring protocols, see the module docstring.
OFFICIAL_PROTOCOL, MMDET3D_PROTOCOL = 'official', 'mmdet3d'
PROTOCOLS = (OFFICIAL_PROTOCOL, MMDET3D_PROTOCOL)
#: Metric whose ``protocol`` argument chooses the result lines (its
#: default is the official protocol; other metrics score as mmdet3d's).
PROTOCOL_METRIC = 'MonoDGPKittiMetric'


def format_kitti_lines(anno: dict, line: str = KITTI_LINE) -> List[str]:
    """One frame's detections (a KittiMetric anno) as KITTI result lines.

    Args:
        anno (dict): ``name``, ``alpha``, ``bbox`` (n, 4), ``dimensions``
            (n, 3) as (l, h, w), ``location`` (n, 3), ``rotation_y``,
            ``score``.
        line (str): Format with the fields ``name alpha x1 y1 x2 y2 h w l
            x y z ry score``: :data:`KITTI_LINE` (mmdet3d's) or
            ``OFFICIAL_KITTI_LINE`` (the official result files).

    Returns:
        list[str]: One line per detection, no newline.
    """
    lines = []
    for i in range(len(anno['score'])):
        x1, y1, x2, y2 = anno['bbox'][i]
        length, height, width = anno['dimensions'][i]
        x, y, z = anno['location'][i]
        lines.append(
            line.format(
                name=anno['name'][i], alpha=anno['alpha'][i], x1=x1, y1=y1,
                x2=x2, y2=y2, h=height, w=width, l=length, x=x, y=y, z=z,
                ry=anno['rotation_y'][i], score=anno['score'][i]))
    return lines


def write_kitti_lines(path: str, lines: Sequence[str]) -> str:
    """Write KITTI result lines, one per row (an empty file for none).

    Args:
        path (str): Output txt; its folder is created.
        lines (Sequence[str]): From :func:`format_kitti_lines`.

    Returns:
        str: ``path``.
    """
    os.makedirs(osp.dirname(osp.abspath(path)), exist_ok=True)
    with open(path, 'w', encoding='utf-8') as f:
        f.writelines(line + '\n' for line in lines)
    return path


def write_kitti_result(path: str, anno: dict, line: str = KITTI_LINE) -> None:
    """Write one frame's detections (a KittiMetric anno) as KITTI txt.

    Args:
        path (str): Output file; an empty file for no detections.
        anno (dict): As :func:`format_kitti_lines`.
        line (str): As :func:`format_kitti_lines`.
    """
    write_kitti_lines(path, format_kitti_lines(anno, line))


def result_protocol(cfg: Config) -> str:
    """The scoring protocol of the config's test evaluator.

    Returns:
        str: The ``protocol`` of a ``MonoDGPKittiMetric`` (``'official'``
        by default), ``'mmdet3d'`` for any other evaluator.
    """
    evaluators = cfg.get('test_evaluator') or []
    if isinstance(evaluators, dict):
        evaluators = [evaluators]
    for evaluator in evaluators:
        if evaluator.get('type') == PROTOCOL_METRIC:
            return evaluator.get('protocol', OFFICIAL_PROTOCOL)
    return MMDET3D_PROTOCOL


def kitti_result_lines(sample: Det3DDataSample,
                       class_names: Sequence[str] = MONO3D_CLASSES,
                       img_shape: Optional[Tuple[int, int]] = None,
                       protocol: str = OFFICIAL_PROTOCOL
                       ) -> List[str]:
    """KITTI result lines of a data sample, as ``MonoDGPKittiMetric``'s
    protocol ``protocol`` scores it.

    - ``'official'``: the official MonoDGP result line, ``Class 0.0 0
      alpha x1 y1 x2 y2 h w l x y z ry score`` with 2 decimals, the
      network's alpha (``pred_instances_3d.alphas``) and 2D box, not
      clipped (the official writer's).
    - ``'mmdet3d'``: ``Class -1 -1 ...`` with 4 decimals (``KITTI_LINE``),
      ``alpha = ry - atan2(x, z)`` wrapped to [-pi, pi] and the model's 2D
      box clipped to the image, as ``KittiMetric`` submissions; for models
      without an alpha of their own.

    Args:
        sample (Det3DDataSample): From :func:`inference_mono_image`.
        class_names (Sequence[str]): Names of the label indices.
        img_shape (tuple[int], optional): (h, w) to clip the 2D boxes to
            under ``'mmdet3d'``. Defaults to ``sample.ori_shape``.
        protocol (str): ``'official'`` or ``'mmdet3d'``.

    Returns:
        list[str]: One line per detection, no newline.
    """
    if protocol not in PROTOCOLS:
        raise ValueError(f'protocol must be one of {PROTOCOLS}, got '
                         f'{protocol!r}')
    pred_3d, pred_2d = sample.pred_instances_3d, sample.pred_instances
    if protocol == OFFICIAL_PROTOCOL:
        return format_kitti_lines(
            official_kitti_anno(pred_3d, pred_2d, class_names),
            OFFICIAL_KITTI_LINE)
    h, w = img_shape or sample.metainfo['ori_shape'][:2]
    boxes = pred_3d.bboxes_3d.tensor.detach().cpu().numpy()
    bboxes = pred_2d.bboxes.detach().cpu().numpy().copy()
    bboxes[:, 0::2] = bboxes[:, 0::2].clip(0, w)
    bboxes[:, 1::2] = bboxes[:, 1::2].clip(0, h)
    scores = pred_3d.scores_3d.detach().cpu().numpy()
    labels = pred_3d.labels_3d.detach().cpu().numpy()
    anno = dict(
        name=[class_names[int(label)] for label in labels],
        alpha=wrap_angle(boxes[:, 6] - np.arctan2(boxes[:, 0], boxes[:, 2])),
        bbox=bboxes,
        dimensions=boxes[:, 3:6],  # (l, h, w)
        location=boxes[:, :3],
        rotation_y=boxes[:, 6],
        score=scores)
    return format_kitti_lines(anno, KITTI_LINE)
