# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Multi-head attention that computes its output only, never its weights.

mmcv's ``MultiheadAttention`` keeps only the output of its
``nn.MultiheadAttention`` but calls it with torch's default
``need_weights=True``, which materialises and averages every attention map
(8 x 1920 x 1920 in the depth encoder); without them torch runs its fused
scaled-dot-product kernel. :class:`MonoDGPMultiheadAttention` is mmcv's
module with an :class:`AttentionOutputOnly` inside: the same parameters
(and state-dict keys), the same output up to float rounding. MonoDGP's
decoder layers and depth encoder build it in place of mmcv's.
"""
from typing import Optional, Tuple

import torch
from mmcv.cnn.bricks.transformer import MultiheadAttention
from torch import Tensor, nn

from ..precision import autocast_dtype

__all__ = ['AttentionOutputOnly', 'MonoDGPMultiheadAttention']


class AttentionOutputOnly(nn.MultiheadAttention):
    """``nn.MultiheadAttention`` that never returns the head-averaged
    attention weights (``need_weights=False``)."""

    def forward(self,
                query: Tensor,
                key: Tensor,
                value: Tensor,
                key_padding_mask: Optional[Tensor] = None,
                need_weights: bool = False,
                attn_mask: Optional[Tensor] = None,
                average_attn_weights: bool = True,
                is_causal: bool = False) -> Tuple[Tensor, None]:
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


class MonoDGPMultiheadAttention(MultiheadAttention):
    """mmcv's ``MultiheadAttention`` (same arguments) around an
    :class:`AttentionOutputOnly`.

    mmcv builds a plain ``nn.MultiheadAttention``; this one is built beside
    it without drawing from the global random generator and takes its
    initial parameters, so a model initialises as with mmcv's module.
    """

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        plain = self.attn
        with torch.random.fork_rng(devices=[]):
            attn = AttentionOutputOnly(
                plain.embed_dim, plain.num_heads, dropout=plain.dropout,
                bias=plain.in_proj_bias is not None,
                add_bias_kv=plain.bias_k is not None,
                add_zero_attn=plain.add_zero_attn, kdim=plain.kdim,
                vdim=plain.vdim, batch_first=plain.batch_first)
        attn.load_state_dict(plain.state_dict())
        self.attn = attn
