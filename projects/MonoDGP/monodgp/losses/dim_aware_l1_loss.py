# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Dimension-aware L1 loss of MonoDETR / MonoDGP."""
from typing import Optional

import torch
from mmdet3d.registry import MODELS
from torch import Tensor, nn

__all__ = ['MonoDGPDimAwareL1Loss']


@MODELS.register_module()
class MonoDGPDimAwareL1Loss(nn.Module):
    """Relative L1 error rescaled to the magnitude of plain L1.

    ``|p - g| / g * c`` per component with the no-grad compensation
    ``c = mean(|p - g|) / mean(|p - g| / g)``, summed and divided by
    ``avg_factor``.

    Args:
        loss_weight (float): Defaults to 1.
    """

    def __init__(self, loss_weight: float = 1.0):
        super().__init__()
        self.loss_weight = loss_weight

    def forward(self,
                pred: Tensor,
                target: Tensor,
                avg_factor: Optional[float] = None) -> Tensor:
        """Args:
            pred (Tensor): (h, w, l), has shape (num_pos, 3).
            target (Tensor): Has shape (num_pos, 3), positive.
            avg_factor (float, optional): Divisor of the sum.

        Returns:
            Tensor: Scalar loss.
        """
        if pred.numel() == 0:
            return pred.sum() * 0
        error = (pred - target).abs()
        relative = error / target
        with torch.no_grad():
            compensation = error.mean() / relative.mean()
        loss = (relative * compensation).sum() / (avg_factor or 1.)
        return self.loss_weight * loss
