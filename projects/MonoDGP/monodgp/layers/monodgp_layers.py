# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""MonoDGP's visual encoder, 2D visual decoder, 3D depth-guided decoder and
depth encoder.

Modified from mmdet 3.3.0
``mmdet/models/layers/transformer/deformable_detr_layers.py``. Both
decoders refine a reference that starts 2-D (cx, cy) and becomes the 6-D
box (cx3d, cy3d, l, r, t, b) after the first layer; their cross-attention
samples around it with :class:`MonoDGPBoxAwareDeformableAttention`.
"""
from typing import List, Optional, Tuple

import torch
from mmcv.cnn import build_norm_layer
from mmcv.cnn.bricks.transformer import FFN
from mmdet.models.layers import (DeformableDetrTransformerDecoder,
                                 DeformableDetrTransformerDecoderLayer,
                                 DeformableDetrTransformerEncoder,
                                 DeformableDetrTransformerEncoderLayer,
                                 DetrTransformerEncoder,
                                 DetrTransformerEncoderLayer,
                                 inverse_sigmoid)
from mmengine.model import ModuleList
from torch import Tensor, nn

from ..precision import float32
from .box_aware_deformable_attention import MonoDGPBoxAwareDeformableAttention
from .output_only_attention import MonoDGPMultiheadAttention

__all__ = [
    'VisualEncoderLayer', 'VisualEncoder', 'VisualDecoderLayer2D',
    'VisualDecoder2D', 'DepthGuidedDecoderLayer3D', 'DepthGuidedDecoder3D',
    'DepthEncoderLayer', 'DepthEncoder', 'refine_reference',
    'scale_by_valid_ratios', 'group_self_attn_mask'
]

#: Per-coordinate index into (w_ratio, h_ratio) for (cx, cy, l, r, t, b).
BOX6D_RATIO_INDEX = (0, 1, 0, 0, 1, 1)


def refine_reference(delta: Tensor, reference: Tensor) -> Tensor:
    """Iterative box refinement in logit space.

    Args:
        delta (Tensor): Regression output, has shape (bs, num_queries, 6).
        reference (Tensor): Has shape (bs, num_queries, 6), or (bs,
            num_queries, 2) for the first layer of the 2D decoder, whose
            refinement only offsets the centre and predicts l, r, t, b
            from scratch.

    Returns:
        Tensor: The refined 6-D box in [0, 1], has shape
        (bs, num_queries, 6) arranged as (cx3d, cy3d, l, r, t, b).
    """
    if reference.shape[-1] == delta.shape[-1]:
        return (delta + inverse_sigmoid(reference)).sigmoid()
    assert reference.shape[-1] == 2, reference.shape
    centre = delta[..., :2] + inverse_sigmoid(reference)
    return torch.cat([centre, delta[..., 2:]], -1).sigmoid()


def _refine_with(reg_branch: nn.Module, query: Tensor,
                 reference: Tensor) -> Tensor:
    """:func:`refine_reference` of ``reg_branch(query)``."""
    return refine_reference(reg_branch(query), reference)


def scale_by_valid_ratios(reference: Tensor, valid_ratios: Tensor) -> Tensor:
    """Scale a normalised reference to every level's valid area.

    Args:
        reference (Tensor): Has shape (bs, num_queries, 2 | 6).
        valid_ratios (Tensor): Has shape (bs, num_levels, 2), arranged as
            (w_ratio, h_ratio).

    Returns:
        Tensor: Has shape (bs, num_queries, num_levels, 2 | 6).
    """
    if reference.shape[-1] == 6:
        # NOTE: the official code multiplies by cat([ratios] * 3), which
        # scales r by the height ratio; all ratios are 1 there (no padding).
        valid_ratios = valid_ratios[..., list(BOX6D_RATIO_INDEX)]
    return reference[:, :, None] * valid_ratios[:, None]


def group_self_attn_mask(num_queries: int, group_size: int,
                         device: torch.device) -> Tensor:
    """Self-attention mask that keeps each query group to itself.

    Args:
        num_queries (int): All queries, a multiple of ``group_size``.
        group_size (int): Queries per group.
        device (torch.device): Device of the mask.

    Returns:
        Tensor: Bool mask of shape (num_queries, num_queries), True where
        attention is not allowed.
    """
    group = torch.arange(num_queries, device=device) // group_size
    return group[:, None] != group[None, :]


class VisualDecoderLayer2D(DeformableDetrTransformerDecoderLayer):
    """2D visual decoder layer: self-attention, box-aware deformable
    cross-attention on the visual memory, FFN (post-norm)."""

    def _init_layers(self) -> None:
        """Initialize self_attn, cross_attn, ffn and norms."""
        self.self_attn = MonoDGPMultiheadAttention(**self.self_attn_cfg)
        self.cross_attn = MonoDGPBoxAwareDeformableAttention(
            **self.cross_attn_cfg)
        self.embed_dims = self.self_attn.embed_dims
        self.ffn = FFN(**self.ffn_cfg)
        self.norms = ModuleList([
            build_norm_layer(self.norm_cfg, self.embed_dims)[1]
            for _ in range(3)
        ])


class DepthGuidedDecoderLayer3D(VisualDecoderLayer2D):
    """3D depth-guided decoder layer.

    Order (as MonoDETR's depth-aware decoder and the official MonoDGP code):
    depth cross-attention on the depth memory -> self-attention ->
    box-aware deformable cross-attention on the visual memory -> FFN, each
    followed by add & LayerNorm.

    Args:
        depth_cross_attn_cfg (dict): Config of the depth cross-attention
            (mmcv ``MultiheadAttention``'s arguments).
        **kwargs: Arguments of ``DeformableDetrTransformerDecoderLayer``.
    """

    def __init__(self,
                 depth_cross_attn_cfg: dict = dict(
                     embed_dims=256, num_heads=8, dropout=0.1),
                 **kwargs) -> None:
        self.depth_cross_attn_cfg = dict(depth_cross_attn_cfg)
        self.depth_cross_attn_cfg.setdefault('batch_first', True)
        super().__init__(**kwargs)

    def _init_layers(self) -> None:
        """Initialize the attentions, ffn and the four norms."""
        super()._init_layers()
        self.depth_cross_attn = MonoDGPMultiheadAttention(
            **self.depth_cross_attn_cfg)
        self.norms = ModuleList([
            build_norm_layer(self.norm_cfg, self.embed_dims)[1]
            for _ in range(4)
        ])

    def forward(self,
                query: Tensor,
                value: Tensor,
                depth_memory: Tensor,
                query_pos: Optional[Tensor] = None,
                self_attn_mask: Optional[Tensor] = None,
                key_padding_mask: Optional[Tensor] = None,
                depth_padding_mask: Optional[Tensor] = None,
                **kwargs) -> Tensor:
        """Forward one layer.

        Args:
            query (Tensor): Has shape (bs, num_queries, dim).
            value (Tensor): Visual memory, has shape (bs, num_feat_points,
                dim).
            depth_memory (Tensor): Depth encoder output, has shape
                (bs, h_dep * w_dep, dim).
            query_pos (Tensor, optional): Has shape (bs, num_queries, dim);
                None in MonoDGP (no positional query in the 3D decoder).
            self_attn_mask (Tensor, optional): Has shape (num_queries,
                num_queries), True where attention is not allowed.
            key_padding_mask (Tensor, optional): Has shape
                (bs, num_feat_points), True at padding.
            depth_padding_mask (Tensor, optional): Has shape
                (bs, h_dep * w_dep), True at padding.
            **kwargs: ``reference_points``, ``spatial_shapes``,
                ``level_start_index`` of the deformable cross-attention.

        Returns:
            Tensor: Has shape (bs, num_queries, dim).
        """
        query = self.depth_cross_attn(
            query=query,
            key=depth_memory,
            value=depth_memory,
            key_padding_mask=depth_padding_mask)
        query = self.norms[0](query)
        query = self.self_attn(
            query=query,
            key=query,
            value=query,
            query_pos=query_pos,
            key_pos=query_pos,
            attn_mask=self_attn_mask)
        query = self.norms[1](query)
        query = self.cross_attn(
            query=query,
            value=value,
            query_pos=query_pos,
            key_padding_mask=key_padding_mask,
            **kwargs)
        query = self.norms[2](query)
        query = self.ffn(query)
        return self.norms[3](query)


class VisualDecoder2D(DeformableDetrTransformerDecoder):
    """2D visual decoder with 6-D iterative box refinement.

    Its last hidden state and (detached) last reference initialise the 3D
    decoder (MonoDGP's decoupled query).
    """
    layer_type = VisualDecoderLayer2D

    def _init_layers(self) -> None:
        """Initialize decoder layers."""
        self.layers = ModuleList([
            self.layer_type(**self.layer_cfg) for _ in range(self.num_layers)
        ])
        self.embed_dims = self.layers[0].embed_dims

    def forward(self, query: Tensor, reference_points: Tensor,
                valid_ratios: Tensor, reg_branches: nn.ModuleList,
                **kwargs) -> Tuple[Tensor, List[Tensor]]:
        """Forward all layers.

        Args:
            query (Tensor): Has shape (bs, num_queries, dim).
            reference_points (Tensor): Initial reference, has shape
                (bs, num_queries, 2) or (bs, num_queries, 6).
            valid_ratios (Tensor): Has shape (bs, num_levels, 2).
            reg_branches (nn.ModuleList): One box branch per layer; the head
                owns them (weights shared between the two decoders).
            **kwargs: Passed to every layer (``value``, ``query_pos``,
                ``key_padding_mask``, ``spatial_shapes``,
                ``level_start_index``, ``self_attn_mask``, ...).

        Returns:
            tuple:
            - hidden_states (Tensor): Has shape (num_decoder_layers, bs,
              num_queries, dim).
            - references (list[Tensor]): num_decoder_layers + 1 detached
              references: the input one, then the refined 6-D box of each
              layer, has shape (bs, num_queries, 6).
        """
        hidden_states, references = [], [reference_points]
        for layer_id, layer in enumerate(self.layers):
            query = layer(
                query,
                reference_points=scale_by_valid_ratios(
                    reference_points, valid_ratios),
                **kwargs)
            # the reference chain stays float32 under bf16 autocast
            reference_points = float32(_refine_with, reg_branches[layer_id],
                                       query, reference_points).detach()
            hidden_states.append(query)
            references.append(reference_points)
        return torch.stack(hidden_states), references


class DepthGuidedDecoder3D(VisualDecoder2D):
    """3D depth-guided decoder (no positional query in MonoDGP)."""
    layer_type = DepthGuidedDecoderLayer3D


class VisualEncoderLayer(DeformableDetrTransformerEncoderLayer):
    """mmdet's Deformable-DETR encoder layer whose self-attention is
    :class:`MonoDGPBoxAwareDeformableAttention` (same parameters, faster CPU
    sampling)."""

    def _init_layers(self) -> None:
        """Initialize self_attn, ffn and norms."""
        self.self_attn = MonoDGPBoxAwareDeformableAttention(
            **self.self_attn_cfg)
        self.embed_dims = self.self_attn.embed_dims
        self.ffn = FFN(**self.ffn_cfg)
        self.norms = ModuleList([
            build_norm_layer(self.norm_cfg, self.embed_dims)[1]
            for _ in range(2)
        ])


class VisualEncoder(DeformableDetrTransformerEncoder):
    """Visual encoder: mmdet's ``DeformableDetrTransformerEncoder`` built
    from :class:`VisualEncoderLayer`."""

    def _init_layers(self) -> None:
        """Initialize encoder layers."""
        if self.num_cp > 0:
            raise NotImplementedError(
                'VisualEncoder does not support num_cp (fairscale '
                'activation checkpointing)')
        self.layers = ModuleList([
            VisualEncoderLayer(**self.layer_cfg)
            for _ in range(self.num_layers)
        ])
        self.embed_dims = self.layers[0].embed_dims


class DepthEncoderLayer(DetrTransformerEncoderLayer):
    """mmdet's DETR encoder layer with :class:`MonoDGPMultiheadAttention`
    (same parameters, the attention maps never materialised)."""

    def _init_layers(self) -> None:
        """Initialize self_attn, ffn and norms."""
        self.self_attn = MonoDGPMultiheadAttention(**self.self_attn_cfg)
        self.embed_dims = self.self_attn.embed_dims
        self.ffn = FFN(**self.ffn_cfg)
        self.norms = ModuleList([
            build_norm_layer(self.norm_cfg, self.embed_dims)[1]
            for _ in range(2)
        ])


class DepthEncoder(DetrTransformerEncoder):
    """The depth predictor's encoder: mmdet's ``DetrTransformerEncoder``
    built from :class:`DepthEncoderLayer`."""

    def _init_layers(self) -> None:
        """Initialize encoder layers."""
        if self.num_cp > 0:
            raise NotImplementedError(
                'DepthEncoder does not support num_cp (fairscale activation '
                'checkpointing)')
        self.layers = ModuleList([
            DepthEncoderLayer(**self.layer_cfg)
            for _ in range(self.num_layers)
        ])
        self.embed_dims = self.layers[0].embed_dims
