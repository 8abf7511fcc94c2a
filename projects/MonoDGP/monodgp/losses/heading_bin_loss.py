# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Multi-bin heading loss of MonoDETR / MonoDGP."""
from typing import Optional

import torch.nn.functional as F
from mmdet3d.registry import MODELS
from torch import Tensor, nn

__all__ = ['MonoDGPHeadingBinLoss']


@MODELS.register_module()
class MonoDGPHeadingBinLoss(nn.Module):
    """Cross-entropy over the bins plus L1 on the ground-truth bin's
    residual, summed and divided by ``avg_factor``.

    mmdet3d's ``MultiBinLoss`` uses sin/cos residuals per bin, so it differs.

    Args:
        num_bins (int): Defaults to 12.
        loss_weight (float): Defaults to 1.
    """

    def __init__(self, num_bins: int = 12, loss_weight: float = 1.0):
        super().__init__()
        self.num_bins = num_bins
        self.loss_weight = loss_weight

    def forward(self,
                pred: Tensor,
                target_bins: Tensor,
                target_residuals: Tensor,
                avg_factor: Optional[float] = None) -> Tensor:
        """Args:
            pred (Tensor): Bin logits then residuals, (num_pos, 2 * bins).
            target_bins (Tensor): int64, (num_pos, ).
            target_residuals (Tensor): (num_pos, ).
            avg_factor (float, optional): Divisor of the sum.

        Returns:
            Tensor: Scalar loss.
        """
        logits, residuals = pred.split(self.num_bins, -1)
        cls_loss = F.cross_entropy(logits, target_bins, reduction='none')
        residual = residuals.gather(-1, target_bins[:, None])[:, 0]
        reg_loss = (residual - target_residuals).abs()
        loss = (cls_loss + reg_loss).sum() / (avg_factor or 1.)
        return self.loss_weight * loss
