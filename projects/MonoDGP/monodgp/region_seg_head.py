# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Region Segmentation Head (RSH) of MonoDGP.

Written from the paper (https://arxiv.org/abs/2410.19590, Sec. 3.2) and the
behaviour of the official code (https://github.com/PuFanqi23/MonoDGP,
``lib/models/monodgp/region_seg_head.py``). Deltas from the official code:
the never-called ``deconv`` layers (0.79 M parameters) and the unused
k-means clustering are left out.
"""
from typing import Dict, List

import torch
import torch.nn.functional as F
from mmcv.cnn import ConvModule
from mmdet3d.registry import MODELS
from mmengine.model import BaseModule
from torch import Tensor, nn

__all__ = ['RegionSegmentationHead', 'SEBlock']


class SEBlock(nn.Module):
    """Squeeze-and-excitation channel re-weighting.

    Args:
        channels (int): Input channels.
        reduction (int): Channel reduction of the bottleneck.
    """

    def __init__(self, channels: int, reduction: int = 16) -> None:
        super().__init__()
        self.fc1 = nn.Conv2d(channels, channels // reduction, 1)
        self.fc2 = nn.Conv2d(channels // reduction, channels, 1)

    def forward(self, x: Tensor) -> Tensor:
        """Args: x (Tensor): (bs, dim, h, w). Returns: same shape."""
        weight = F.adaptive_avg_pool2d(x, 1)  # (bs, dim, 1, 1)
        weight = torch.sigmoid(self.fc2(F.relu(self.fc1(weight))))
        return x * weight


@MODELS.register_module()
class RegionSegmentationHead(BaseModule):
    """Predicts per-level foreground probabilities and enhances features.

    Top-down merge of the levels (FPN-like: 1x1 conv + GN lateral plus the
    bilinearly upsampled coarser level), an SE block per level, and a
    two-conv probability head per level. The enhanced feature of a level is
    the projected input feature times its probability; the segment mask is
    ``probability > seg_threshold`` (a hard 0/1 map, no gradient), which
    MonoDGP adds to the depth encoder's positional encoding.

    Args:
        num_levels (int): Feature levels. Defaults to 4.
        embed_dims (int): Channels of every level. Defaults to 256.
        se_reduction (int): SE bottleneck reduction. Defaults to 16.
        prob_eps (float): Probabilities are clamped to
            [prob_eps, 1 - prob_eps]. Defaults to 1e-5.
        seg_threshold (float, optional): Foreground threshold of the
            segment mask; None disables the mask (the paper's "w/o" row).
            Defaults to 0.5.
        norm_cfg (dict): Norm of the lateral projections.
        init_cfg (dict, optional): Initialisation config.
    """

    def __init__(self,
                 num_levels: int = 4,
                 embed_dims: int = 256,
                 se_reduction: int = 16,
                 prob_eps: float = 1e-5,
                 seg_threshold: float = 0.5,
                 norm_cfg: dict = dict(type='GN', num_groups=32),
                 init_cfg=None) -> None:
        super().__init__(init_cfg=init_cfg)
        self.prob_eps = prob_eps
        self.seg_threshold = seg_threshold
        self.input_proj = nn.ModuleList([
            ConvModule(
                embed_dims,
                embed_dims,
                1,
                bias=True,
                norm_cfg=norm_cfg,
                act_cfg=None) for _ in range(num_levels)
        ])
        self.attention = nn.ModuleList(
            [SEBlock(embed_dims, se_reduction) for _ in range(num_levels)])
        self.pred = nn.ModuleList([
            nn.Sequential(
                nn.Conv2d(embed_dims, embed_dims, 3, padding=1),
                nn.ReLU(inplace=True), nn.Conv2d(embed_dims, 1, 3, padding=1))
            for _ in range(num_levels)
        ])

    def forward(self, mlvl_feats: List[Tensor]) -> Dict[str, List[Tensor]]:
        """Forward the head.

        Args:
            mlvl_feats (list[Tensor]): Projected features, each of shape
                (bs, dim, h_lvl, w_lvl); every level is half the size of the
                previous one.

        Returns:
            dict: ``mlvl_feats`` (enhanced features, same shapes),
            ``region_probs`` (each (bs, 1, h_lvl, w_lvl), in (0, 1)) and
            ``seg_masks`` (each (bs, 1, h_lvl, w_lvl), 0/1 floats, or None
            when ``seg_threshold`` is None).
        """
        merged = [None] * len(mlvl_feats)
        merged[-1] = self.input_proj[-1](mlvl_feats[-1])
        for lvl in range(len(mlvl_feats) - 2, -1, -1):
            coarser = F.interpolate(
                merged[lvl + 1],
                scale_factor=2,
                mode='bilinear',
                align_corners=True)
            lateral = self.input_proj[lvl](mlvl_feats[lvl])
            if coarser.shape[-2:] != lateral.shape[-2:]:
                raise ValueError(
                    'RegionSegmentationHead needs each level to be half the '
                    f'size of the previous one; got {tuple(lateral.shape)} '
                    f'and {tuple(merged[lvl + 1].shape)}. Use an input size '
                    'divisible by the largest stride (64 for 4 levels).')
            merged[lvl] = lateral + coarser
        region_probs = [
            torch.sigmoid(pred(att(feat))).clamp(self.prob_eps,
                                                 1 - self.prob_eps)
            for feat, att, pred in zip(merged, self.attention, self.pred)
        ]
        enhanced = [
            feat * prob for feat, prob in zip(mlvl_feats, region_probs)
        ]
        seg_masks = None
        if self.seg_threshold is not None:
            seg_masks = [(prob > self.seg_threshold).to(prob.dtype)
                         for prob in region_probs]
        return dict(
            mlvl_feats=enhanced, region_probs=region_probs,
            seg_masks=seg_masks)
