# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""The official MonoDGP result files, as its evaluation reads them back.

The official tester (``Tester.save_results`` in
``lib/helpers/tester_helper.py`` of https://github.com/PuFanqi23/MonoDGP)
writes one line per decoded detection,
``Class 0.0 0 alpha x1 y1 x2 y2 h w l x y z ry score``:

- truncation ``0.0`` and occlusion ``0``;
- the network's own alpha and 2D box, the box not clipped to the image;
- every detection the decoding keeps (class probability >= 0.2), none
  dropped for lying outside the image;
- every value printed with 2 decimals.

``KITTI_Dataset.eval`` then reads those files back, so the official AP is
the AP of the rounded values: ties of the rounded scores and the
minimum-height cut (40 / 25 / 25 px) of the rounded 2D boxes depend on the
rounding. :func:`official_kitti_anno` gives exactly the values the official
evaluation reads, as a KITTI anno (the input of mmdet3d's ``kitti_eval``);
:data:`OFFICIAL_KITTI_LINE` is the line they are written with.
"""
from typing import Sequence, Union

import numpy as np
from mmengine.structures import InstanceData
from torch import Tensor

__all__ = [
    'OFFICIAL_KITTI_LINE', 'OFFICIAL_DECIMALS', 'round_as_written',
    'official_kitti_anno', 'empty_kitti_anno'
]

#: Decimals of every value of the official result files.
OFFICIAL_DECIMALS = 2
#: The official result line (``write_kitti_result``'s ``line`` argument).
OFFICIAL_KITTI_LINE = ('{name} 0.0 0 {alpha:.2f} {x1:.2f} {y1:.2f} {x2:.2f} '
                       '{y2:.2f} {h:.2f} {w:.2f} {l:.2f} {x:.2f} {y:.2f} '
                       '{z:.2f} {ry:.2f} {score:.2f}')
#: Values of the Camera box tensor that a result line carries:
#: (x, y, z) bottom centre, (l, h, w), ry.
BOX_3D_DIM = 7


def empty_kitti_anno() -> dict:
    """The KITTI anno of a frame without detections (mmdet3d's layout)."""
    return dict(
        name=np.array([]),
        truncated=np.array([]),
        occluded=np.array([]),
        alpha=np.array([]),
        bbox=np.zeros([0, 4]),
        dimensions=np.zeros([0, 3]),
        location=np.zeros([0, 3]),
        rotation_y=np.array([]),
        score=np.array([]))


def round_as_written(values) -> np.ndarray:
    """Each value printed with :data:`OFFICIAL_DECIMALS` decimals and read
    back, as the official evaluation sees it.

    Printing rounds the exact binary value (``'%.2f'``), which is not
    always what ``np.round`` gives.

    Args:
        values (array-like): Any shape.

    Returns:
        np.ndarray: float64, same shape.
    """
    values = np.asarray(values, np.float64)
    if values.size == 0:
        return values.copy()
    return np.char.mod(f'%.{OFFICIAL_DECIMALS}f', values).astype(np.float64)


def official_kitti_anno(pred_3d: Union[InstanceData, dict],
                        pred_2d: Union[InstanceData, dict],
                        class_names: Sequence[str]) -> dict:
    """One frame's detections as the official evaluation reads them.

    Args:
        pred_3d (InstanceData | dict): ``bboxes_3d`` (Camera boxes, bottom
            centre; (n, >= 7) tensor), ``scores_3d`` (n, ), ``labels_3d``
            (n, ) and ``alphas`` (n, ), the predicted alpha.
        pred_2d (InstanceData | dict): ``bboxes`` (n, 4) (x1, y1, x2, y2), the
            network's 2D boxes of the same detections in the same order.
        class_names (Sequence[str]): Names of the label indices.

    Returns:
        dict: KITTI anno: ``name``, ``truncated`` (0.0), ``occluded`` (0),
        ``alpha``, ``bbox`` (n, 4), ``dimensions`` (n, 3) as (l, h, w),
        ``location`` (n, 3), ``rotation_y``, ``score``; every value
        rounded by :func:`round_as_written`.

    Raises:
        ValueError: If ``alphas`` or the 2D boxes are missing, or the 2D
            and 3D detections differ in number.
    """
    num = len(pred_3d['scores_3d']) if 'scores_3d' in pred_3d else 0
    if num == 0:
        return empty_kitti_anno()
    if 'alphas' not in pred_3d or 'bboxes' not in pred_2d:
        raise ValueError(
            "the official protocol needs the network's alpha "
            '(pred_instances_3d.alphas) and 2D boxes (pred_instances.bboxes)'
            "; score models without them with protocol='mmdet3d'")
    if len(pred_2d['bboxes']) != num:
        raise ValueError(f"{len(pred_2d['bboxes'])} 2D boxes for {num} 3D "
                         'detections: the official protocol needs the 2D '
                         'box of each 3D detection')
    boxes = round_as_written(
        _numpy(pred_3d['bboxes_3d'].tensor[:, :BOX_3D_DIM]))
    return dict(
        name=np.array([
            class_names[int(label)] for label in _numpy(pred_3d['labels_3d'])
        ]),
        truncated=np.zeros(num),
        occluded=np.zeros(num, np.int64),
        alpha=round_as_written(_numpy(pred_3d['alphas'])),
        bbox=round_as_written(_numpy(pred_2d['bboxes'])),
        dimensions=boxes[:, 3:6],
        location=boxes[:, :3],
        rotation_y=boxes[:, 6],
        score=round_as_written(_numpy(pred_3d['scores_3d'])))


def _numpy(tensor: Tensor) -> np.ndarray:
    """A detached CPU copy as numpy."""
    return tensor.detach().cpu().numpy()
