# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Match costs on MonoDGP's normalised 6-D box for mmdet's assigner."""
from typing import Optional

import torch
from mmdet3d.registry import TASK_UTILS
from mmengine.structures import InstanceData
from torch import Tensor

__all__ = ['MonoDGPCenter3DL1Cost', 'MonoDGPBoxSidesL1Cost']


class _NormalisedL1Cost:
    """L1 distance between one already-normalised field of preds and gts.

    mmdet's ``BBoxL1Cost`` normalises boxes by ``img_shape`` itself; the
    6-D box is normalised already, so this reads the field directly.
    """
    field = ''

    def __init__(self, weight: float = 1.0) -> None:
        self.weight = weight

    def __call__(self,
                 pred_instances: InstanceData,
                 gt_instances: InstanceData,
                 img_meta: Optional[dict] = None,
                 **kwargs) -> Tensor:
        """Returns: Tensor of shape (num_preds, num_gts)."""
        pred = getattr(pred_instances, self.field)
        gt = getattr(gt_instances, self.field)
        return torch.cdist(pred, gt, p=1) * self.weight


@TASK_UTILS.register_module()
class MonoDGPCenter3DL1Cost(_NormalisedL1Cost):
    """L1 cost of the projected 3D centres (field ``centers``, (n, 2))."""
    field = 'centers'


@TASK_UTILS.register_module()
class MonoDGPBoxSidesL1Cost(_NormalisedL1Cost):
    """L1 cost of the distances (l, r, t, b) from the projected centre to
    the 2D box sides (field ``sides``, (n, 4))."""
    field = 'sides'
