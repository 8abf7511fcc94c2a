# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""MonoDGP's visual encoder, 2D visual decoder and 3D depth-guided decoder.

Modified from mmdet 3.3.0
``mmdet/models/layers/transformer/deformable_detr_layers.py``. Both
decoders refine a reference that starts 2-D (cx, cy) and becomes the 6-D
box (cx3d, cy3d, l, r, t, b) after the first layer; their cross-attention
samples around it with :class:`MonoDGPBoxAwareDeformableAttention`.
"""
from typing import List, Optional, Tuple

import torch
import torch.nn.functional as F
from mmcv.cnn import build_norm_layer
from mmcv.cnn.bricks.transformer import FFN, MultiheadAttention
from mmdet.models.layers import (DeformableDetrTransformerDecoder,
                                 DeformableDetrTransformerDecoderLayer,
                                 DeformableDetrTransformerEncoder,
                                 DeformableDetrTransformerEncoderLayer,
                                 inverse_sigmoid)
from mmengine.model import ModuleList
from torch import Tensor, nn

from ..precision import autocast_dtype, float32
from .box_aware_deformable_attention import MonoDGPBoxAwareDeformableAttention
from .cpu_dropout import drop

__all__ = [
    'VisualEncoderLayer', 'VisualEncoder', 'VisualDecoderLayer2D',
    'VisualDecoder2D', 'DepthGuidedDecoderLayer3D', 'DepthGuidedDecoder3D',
    'refine_reference', 'scale_by_valid_ratios', 'group_self_attn_mask',
    'AttentionOutputOnly', 'attention_outputs_only'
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


class AttentionOutputOnly(nn.MultiheadAttention):
    """``nn.MultiheadAttention`` that never returns the head-averaged
    attention weights (``need_weights=False``).

    mmcv's ``MultiheadAttention`` keeps only the output of its
    ``nn.MultiheadAttention`` but calls it with torch's default
    ``need_weights=True``, which materialises and averages every attention
    map (8 x 1920 x 1920 in the depth encoder); without them torch runs
    its fused scaled-dot-product kernel. Same parameters, same output up
    to float rounding.

    In training on CPU with attention dropout and ``cpu_dropout='pcg64'``
    (set by :func:`~.cpu_dropout.use_cpu_dropout`), the attention runs as
    explicit matrix products, so that its probabilities are dropped with a
    PCG64 mask (torch's kernel draws its own by ``bernoulli_``).
    """
    cpu_dropout = 'torch'

    def forward(self,
                query: Tensor,
                key: Tensor,
                value: Tensor,
                key_padding_mask: Optional[Tensor] = None,
                need_weights: bool = False,
                attn_mask: Optional[Tensor] = None,
                average_attn_weights: bool = True,
                is_causal: bool = False) -> Tuple[Tensor, None]:
        if (self.training and self.dropout > 0
                and self.cpu_dropout == 'pcg64'
                and query.device.type == 'cpu' and self._qkv_same_embed_dim
                and self.bias_k is None and not self.add_zero_attn
                and not is_causal):
            return self._explicit_attention(query, key, value,
                                            key_padding_mask, attn_mask), None
        dtype = autocast_dtype(query.device.type)
        if dtype is not None:
            # what autocast makes of the projections anyway; torch 2.1 then
            # builds its float masks in that dtype too (its fused kernel
            # refuses a float32 mask beside half-precision queries)
            query, key, value = (x.to(dtype) for x in (query, key, value))
        return super().forward(
            query,
            key,
            value,
            key_padding_mask=key_padding_mask,
            need_weights=False,
            attn_mask=attn_mask,
            average_attn_weights=average_attn_weights,
            is_causal=is_causal)

    def _explicit_attention(self, query: Tensor, key: Tensor, value: Tensor,
                            key_padding_mask: Optional[Tensor],
                            attn_mask: Optional[Tensor]) -> Tensor:
        """Attention with PCG64 dropout of its probabilities.

        Args:
            query (Tensor): (num_queries, bs, embed_dims), batch first if
                ``self.batch_first``; key and value likewise with
                num_keys.
            key_padding_mask (Tensor, optional): (bs, num_keys), True or
                -inf where a key is ignored.
            attn_mask (Tensor, optional): (num_queries, num_keys) or
                (bs * num_heads, num_queries, num_keys), True or -inf where
                attention is not allowed.

        Returns:
            Tensor: Shaped as ``query``.
        """
        if self.batch_first:
            query, key, value = (x.transpose(0, 1)
                                 for x in (query, key, value))
        num_queries, bs, embed_dims = query.shape
        num_keys = key.shape[0]
        heads = self.num_heads
        biases = (self.in_proj_bias.chunk(3) if self.in_proj_bias is not None
                  else (None, None, None))

        def split_heads(x, weight, bias):
            # (len, bs, embed_dims) -> (bs, heads, len, head_dims)
            x = F.linear(x, weight, bias).view(x.shape[0], bs, heads, -1)
            return x.permute(1, 2, 0, 3)

        q, k, v = (
            split_heads(x, w, b) for x, w, b in zip((
                query, key, value), self.in_proj_weight.chunk(3), biases))
        logits = torch.matmul(q * self.head_dim**-0.5, k.transpose(-1, -2))
        masks = []
        if attn_mask is not None:
            masks.append(attn_mask if attn_mask.dim() == 2 else
                         attn_mask.view(bs, heads, num_queries, num_keys))
        if key_padding_mask is not None:
            masks.append(key_padding_mask.view(bs, 1, 1, num_keys))
        # in place on the product's output (its backward does not read
        # it); a mask with nothing to mask is skipped
        for mask in masks:
            if not mask.any():
                continue
            if mask.dtype == torch.bool:
                logits.masked_fill_(mask, float('-inf'))
            else:
                logits.add_(mask)
        # the dropout's scale goes on the product with the values, a
        # tensor head_dims / num_keys the size of the probabilities
        attn, scale = drop(logits.softmax(-1), self.dropout)
        out = torch.matmul(attn, v).mul_(scale).permute(2, 0, 1, 3).reshape(
            num_queries, bs, embed_dims)
        out = self.out_proj(out)
        return out.transpose(0, 1) if self.batch_first else out


def attention_outputs_only(module: nn.Module) -> nn.Module:
    """Make every ``nn.MultiheadAttention`` in ``module`` an
    :class:`AttentionOutputOnly` (in place; parameters untouched)."""
    for child in module.modules():
        if type(child) is nn.MultiheadAttention:
            child.__class__ = AttentionOutputOnly
    return module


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
        self.self_attn = MultiheadAttention(**self.self_attn_cfg)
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
            (mmcv ``MultiheadAttention``).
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
        self.depth_cross_attn = MultiheadAttention(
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
