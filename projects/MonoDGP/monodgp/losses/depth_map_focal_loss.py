# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Foreground depth-map loss of MonoDETR / MonoDGP (CaDDN's DDN loss)."""
from typing import List, Tuple

import torch
from mmdet3d.registry import MODELS
from torch import Tensor, nn

from ..depth_bins import lid_bin_indices

__all__ = ['MonoDGPDepthMapFocalLoss']


def _slice_bounds(start: Tensor, stop: Tensor,
                  size: int) -> Tuple[Tensor, Tensor]:
    """What ``range(size)[start:stop]`` keeps, as [lo, hi) per element
    (a negative bound counts from the end, then both are clipped), so that
    the mask below paints what tensor slicing would."""
    lo = torch.where(start < 0, start + size, start).clamp(0, size)
    hi = torch.where(stop < 0, stop + size, stop).clamp(0, size)
    return lo, hi


def _in_slices(corners: Tensor, height: int, width: int) -> Tensor:
    """(n, height, width) bool: the pixels of ``map[y1:y2, x1:x2]`` for
    each integer (x1, y1, x2, y2) of ``corners`` (n, 4), without reading
    the corners on the host."""
    x1, x2 = _slice_bounds(corners[:, 0], corners[:, 2], width)
    y1, y2 = _slice_bounds(corners[:, 1], corners[:, 3], height)
    cols = torch.arange(width, device=corners.device)
    rows = torch.arange(height, device=corners.device)
    in_x = (cols >= x1[:, None]) & (cols < x2[:, None])
    in_y = (rows >= y1[:, None]) & (rows < y2[:, None])
    return in_y[:, :, None] & in_x[:, None, :]


@MODELS.register_module()
class MonoDGPDepthMapFocalLoss(nn.Module):
    """Softmax focal loss over LID depth bins with foreground weighting.

    The target map (at the logits' resolution) paints every ground-truth
    2D box (floor of the top-left, ceil of the bottom-right corner) with
    its object's depth, far to near so nearer objects win; background is 0,
    i.e. the out-of-range bin. The one-hot target gets ``onehot_eps`` on
    every bin as in the official code. Pixels inside any box weigh
    ``fg_weight``, the others ``bg_weight``; the sum is divided by the
    number of pixels.

    Args:
        num_bins (int): LID bins (the logits have num_bins + 1 channels).
        depth_min (float): Defaults to 1e-3.
        depth_max (float): Defaults to 60.
        alpha (float): Focal alpha. Defaults to 0.25.
        gamma (float): Focal gamma. Defaults to 2.
        fg_weight (float): Defaults to 13.
        bg_weight (float): Defaults to 1.
        onehot_eps (float): Defaults to 1e-6.
        loss_weight (float): Defaults to 1.
    """

    def __init__(self,
                 num_bins: int = 80,
                 depth_min: float = 1e-3,
                 depth_max: float = 60.0,
                 alpha: float = 0.25,
                 gamma: float = 2.0,
                 fg_weight: float = 13.0,
                 bg_weight: float = 1.0,
                 onehot_eps: float = 1e-6,
                 loss_weight: float = 1.0) -> None:
        super().__init__()
        self.num_bins = num_bins
        self.depth_min = depth_min
        self.depth_max = depth_max
        self.alpha = alpha
        self.gamma = gamma
        self.fg_weight = fg_weight
        self.bg_weight = bg_weight
        self.onehot_eps = onehot_eps
        self.loss_weight = loss_weight

    def build_targets(self, shape, bboxes: List[Tensor],
                      depths: List[Tensor]):
        """Depth map and foreground mask.

        Args:
            shape (tuple): (bs, h_dep, w_dep).
            bboxes (list[Tensor]): Per image (num_gts, 4) boxes (x1, y1,
                x2, y2) normalised by the input size.
            depths (list[Tensor]): Per image (num_gts, ) depths.

        Returns:
            tuple[Tensor]: depth map (bs, h_dep, w_dep) and bool
            foreground mask of the same shape.
        """
        _, height, width = shape
        maps, masks = [], []
        for boxes, depth in zip(bboxes, depths):
            boxes = boxes * boxes.new_tensor([width, height, width, height])
            corners = torch.cat([boxes[:, :2].floor(), boxes[:, 2:].ceil()], 1)
            inside = _in_slices(corners.long(), height, width)
            # painted far to near: where boxes overlap, the nearest wins
            painted = torch.where(inside, depth[:, None, None],
                                  depth.new_tensor(float('inf')))
            value = painted.min(0).values if len(depth) else \
                painted.new_zeros((height, width))
            mask = inside.any(0)
            maps.append(torch.where(mask, value, value.new_zeros(())))
            masks.append(mask)
        return torch.stack(maps), torch.stack(masks)

    def forward(self, depth_logits: Tensor, bboxes: List[Tensor],
                depths: List[Tensor]) -> Tensor:
        """Args:
            depth_logits (Tensor): Has shape (bs, num_bins + 1, h, w).
            bboxes (list[Tensor]): See :meth:`build_targets`.
            depths (list[Tensor]): See :meth:`build_targets`.

        Returns:
            Tensor: Scalar loss.
        """
        bs, _, height, width = depth_logits.shape
        depth_map, fg_mask = self.build_targets((bs, height, width), bboxes,
                                                depths)
        target = lid_bin_indices(depth_map, self.num_bins, self.depth_min,
                                 self.depth_max)
        log_prob = depth_logits.log_softmax(1)
        focal = -self.alpha * (1 - log_prob.exp()).pow(self.gamma) * log_prob
        onehot = torch.zeros_like(focal).scatter_(1, target[:, None], 1.)
        loss = ((onehot + self.onehot_eps) * focal).sum(1)  # (bs, h, w)
        weights = torch.where(fg_mask, self.fg_weight, self.bg_weight)
        loss = (loss * weights).sum() / fg_mask.numel()
        return self.loss_weight * loss
