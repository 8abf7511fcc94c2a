# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Depth predictor and depth encoder of MonoDGP (from MonoDETR).

Written from the official code's behaviour
(https://github.com/PuFanqi23/MonoDGP,
``lib/models/monodgp/depth_predictor/depth_predictor.py``). Delta: the
official ``depth_pos_embed`` (an ``nn.Embedding(61, 256)`` whose output is
computed and then discarded) is left out.
"""
from typing import Dict, List, Optional

import torch
import torch.nn.functional as F
from mmcv.cnn import ConvModule
from mmdet3d.registry import MODELS
from mmengine.model import BaseModule
from torch import Tensor

from .depth_bins import lid_bin_values
from .layers import DepthEncoder
from .precision import float32

__all__ = ['MonoDGPDepthPredictor']


@MODELS.register_module()
class MonoDGPDepthPredictor(BaseModule):
    """Foreground depth-map classifier and one-layer depth encoder.

    Fuses the first three levels at stride 16 (3x3 stride-2 conv on the
    stride-8 level, 1x1 conv on stride 16, bilinear resize + 1x1 conv on
    stride 32, each with GN, averaged), applies two 3x3 conv + GN + ReLU
    blocks and a 1x1 classifier over ``num_bins + 1`` LID bins. The depth
    encoder (a DETR encoder layer) turns the fused stride-16 features into
    the depth memory that the 3D decoder cross-attends to; its positional
    encoding is the level's sine encoding plus the RSH segment mask.

    Args:
        embed_dims (int): Channels. Defaults to 256.
        num_bins (int): LID bins (one more "out of range" bin is added).
            Defaults to 80.
        depth_min (float): Defaults to 1e-3.
        depth_max (float): Defaults to 60.
        encoder (dict): Config of ``mmdet.DetrTransformerEncoder`` (built as
            :class:`~.layers.DepthEncoder`).
        norm_cfg (dict): Norm of the convs.
        init_cfg (dict, optional): Initialisation config.
    """

    def __init__(self,
                 embed_dims: int = 256,
                 num_bins: int = 80,
                 depth_min: float = 1e-3,
                 depth_max: float = 60.0,
                 encoder: dict = dict(
                     num_layers=1,
                     layer_cfg=dict(
                         self_attn_cfg=dict(
                             embed_dims=256, num_heads=8, dropout=0.1),
                         ffn_cfg=dict(
                             embed_dims=256,
                             feedforward_channels=256,
                             ffn_drop=0.1))),
                 norm_cfg: dict = dict(type='GN', num_groups=32),
                 init_cfg=None) -> None:
        super().__init__(init_cfg=init_cfg)
        self.num_bins = num_bins
        self.depth_min = depth_min
        self.depth_max = depth_max
        self.register_buffer(
            'bin_values', lid_bin_values(num_bins, depth_min, depth_max))

        def conv(kernel_size, stride=1, act=None):
            return ConvModule(
                embed_dims,
                embed_dims,
                kernel_size,
                stride=stride,
                padding=kernel_size // 2,
                bias=True,
                norm_cfg=norm_cfg,
                act_cfg=act)

        self.downsample = conv(3, stride=2)
        self.proj = conv(1)
        self.upsample = conv(1)
        self.depth_head = torch.nn.Sequential(
            conv(3, act=dict(type='ReLU')), conv(3, act=dict(type='ReLU')))
        self.depth_classifier = torch.nn.Conv2d(embed_dims, num_bins + 1, 1)
        self.depth_encoder = DepthEncoder(**encoder)

    def weighted_depth(self, depth_logits: Tensor) -> Tensor:
        """Softmax-weighted bin depth.

        Args:
            depth_logits (Tensor): Has shape (bs, num_bins + 1, h, w).

        Returns:
            Tensor: Has shape (bs, h, w).
        """
        return (depth_logits.softmax(1) *
                self.bin_values.view(1, -1, 1, 1)).sum(1)

    def forward(self, mlvl_feats: List[Tensor], mask: Tensor, pos: Tensor,
                seg_mask: Optional[Tensor] = None) -> Dict[str, Tensor]:
        """Predict the depth map and encode the depth memory.

        Args:
            mlvl_feats (list[Tensor]): At least 3 levels (strides 8, 16,
                32), each (bs, dim, h_lvl, w_lvl).
            mask (Tensor): Padding mask of the stride-16 level, has shape
                (bs, h_dep, w_dep), True at padding.
            pos (Tensor): Sine positional encoding of that level, has shape
                (bs, dim, h_dep, w_dep).
            seg_mask (Tensor, optional): RSH segment mask of that level, has
                shape (bs, 1, h_dep, w_dep); added to ``pos``.

        Returns:
            dict: ``depth_logits`` (bs, num_bins + 1, h_dep, w_dep),
            ``weighted_depth`` (bs, h_dep, w_dep), the softmax-weighted bin
            depth, ``depth_memory`` (bs, h_dep * w_dep, dim) and
            ``depth_padding_mask`` (bs, h_dep * w_dep).
        """
        feat16 = self.proj(mlvl_feats[1])
        feat32 = self.upsample(
            F.interpolate(
                mlvl_feats[2], size=feat16.shape[-2:], mode='bilinear'))
        feat8 = self.downsample(mlvl_feats[0])
        feat = self.depth_head((feat8 + feat16 + feat32) / 3)
        depth_logits = self.depth_classifier(feat)
        weighted_depth = float32(self.weighted_depth, depth_logits)
        if seg_mask is not None:
            pos = pos + seg_mask
        # (bs, dim, h, w) -> (bs, h * w, dim)
        depth_padding_mask = mask.flatten(1)
        depth_memory = self.depth_encoder(
            query=feat.flatten(2).transpose(1, 2),
            query_pos=pos.flatten(2).transpose(1, 2),
            key_padding_mask=depth_padding_mask)
        return dict(
            depth_logits=depth_logits,
            weighted_depth=weighted_depth,
            depth_memory=depth_memory,
            depth_padding_mask=depth_padding_mask)
