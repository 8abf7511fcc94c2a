# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Multi-scale Dice loss of MonoDGP's Region Segmentation Head."""
from typing import List

import torch.nn.functional as F
from mmdet3d.registry import MODELS
from torch import Tensor, nn

__all__ = ['RegionDiceLoss']


@MODELS.register_module()
class RegionDiceLoss(nn.Module):
    """Dice loss over the whole batch per level, summed over levels.

    ``loss_i = 1 - (2 * sum(p * g) + smooth) / (sum(p) + sum(g) + smooth)``
    with sums over every pixel of every image (mmdet's ``DiceLoss`` works
    per image, so it differs), and the region mask ``g`` resized
    bilinearly (align_corners=True) to each level, which softens borders.

    Args:
        smooth (float): Smoothing term. Defaults to 1.
        loss_weight (float): Defaults to 1.
    """

    def __init__(self, smooth: float = 1.0, loss_weight: float = 1.0):
        super().__init__()
        self.smooth = smooth
        self.loss_weight = loss_weight

    def forward(self, region_probs: List[Tensor], gt_mask: Tensor) -> Tensor:
        """Args:
            region_probs (list[Tensor]): Each (bs, 1, h_lvl, w_lvl).
            gt_mask (Tensor): Region mask at input resolution, (bs, h, w).

        Returns:
            Tensor: Scalar loss.
        """
        gt_mask = gt_mask[:, None].to(region_probs[0].dtype)
        loss = 0
        for prob in region_probs:
            target = F.interpolate(
                gt_mask, size=prob.shape[-2:], mode='bilinear',
                align_corners=True)
            dice = (2 * (prob * target).sum() + self.smooth) / (
                prob.sum() + target.sum() + self.smooth)
            loss = loss + 1 - dice
        return self.loss_weight * loss
