# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Laplacian aleatoric-uncertainty depth loss (MonoDGP eq. 4)."""
from typing import Optional

import torch
from mmdet3d.registry import MODELS
from torch import Tensor, nn

__all__ = ['MonoDGPLaplacianDepthLoss', 'OFFICIAL_SQRT2']

#: sqrt(2) as the official code writes it.
OFFICIAL_SQRT2 = 1.4142


@MODELS.register_module()
class MonoDGPLaplacianDepthLoss(nn.Module):
    """``scale * exp(-s) * |Z - Z_gt| + s`` with ``s = log(sigma)``.

    mmdet3d's ``UncertainL1Loss`` computes ``exp(-s) * |d| + alpha * s``,
    without the factor on the first term, so it is not reused.

    Args:
        scale (float): Factor of the L1 term: sqrt(2) of the Laplacian
            likelihood, written 1.4142 in the official code (the default,
            :data:`OFFICIAL_SQRT2`); ``math.sqrt(2)`` differs by 1e-5
            relative.
        loss_weight (float): Defaults to 1.
    """

    def __init__(self, scale: float = OFFICIAL_SQRT2, loss_weight: float = 1.):
        super().__init__()
        self.scale = scale
        self.loss_weight = loss_weight

    def forward(self,
                pred: Tensor,
                target: Tensor,
                avg_factor: Optional[float] = None) -> Tensor:
        """Args:
            pred (Tensor): (depth, log_sigma), has shape (num_pos, 2).
            target (Tensor): Has shape (num_pos, ).
            avg_factor (float, optional): Divisor of the sum.

        Returns:
            Tensor: Scalar loss.
        """
        depth, log_sigma = pred.unbind(-1)
        loss = self.scale * torch.exp(-log_sigma) * (depth - target).abs() \
            + log_sigma
        return self.loss_weight * loss.sum() / (avg_factor or 1.)
