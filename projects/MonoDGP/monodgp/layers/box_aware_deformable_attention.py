# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Deformable attention sampled around a 6-D (projected centre + box) ref.

Modified from mmcv 2.1.0 ``mmcv/ops/multi_scale_deform_attn.py``: the
sampling locations accept MonoDGP's 6-D reference, and on CPU the sampling
runs as one sparse matrix product (``sparse_deformable_sampling.py``)
instead of mmcv's grid_sample fallback; mmcv's CUDA kernel is used on GPU.
"""
import contextlib

import torch
from mmcv.ops import MultiScaleDeformableAttention
from mmcv.ops.multi_scale_deform_attn import (
    MultiScaleDeformableAttnFunction, multi_scale_deformable_attn_pytorch)
from mmcv.utils import IS_CUDA_AVAILABLE
from mmdet3d.registry import MODELS
from torch import Tensor, nn

from ..precision import float32
from .sparse_deformable_sampling import multi_scale_deformable_attn_sparse

__all__ = [
    'MonoDGPBoxAwareDeformableAttention', 'box6d_to_sampling_box',
    'CPU_SAMPLERS', 'use_cpu_sampler'
]

#: CPU implementations of the sampling, by ``cpu_sampler`` name: the
#: sparse product (the default: faster, benchmark.py's ``torch`` against
#: ``torch-grid-sample`` rows) and mmcv's grid_sample fallback (the
#: official code's CPU path, and what tracers and ONNX export see as
#: standard ops).
CPU_SAMPLERS = {
    'sparse': multi_scale_deformable_attn_sparse,
    'grid_sample': multi_scale_deformable_attn_pytorch,
}


def box6d_to_sampling_box(reference_points: Tensor) -> Tensor:
    """Turn a 6-D reference into mmcv's 4-D (cx, cy, w, h) reference.

    MonoDGP samples at ``(cx3d, cy3d) + offset / num_points * (l + r,
    t + b) / 2``: the box is anchored at the projected 3D centre, not at the
    2D box centre. mmcv's 4-D branch computes ``(cx, cy) + offset /
    num_points * (w, h) * 0.5``, so ``w = l + r`` and ``h = t + b`` give
    the same locations with the same operation order.

    Args:
        reference_points (Tensor): Has shape (..., 6), last dimension
            arranged as (cx3d, cy3d, l, r, t, b).

    Returns:
        Tensor: Has shape (..., 4), arranged as (cx3d, cy3d, l + r, t + b).
    """
    cx, cy, left, right, top, bottom = reference_points.unbind(-1)
    return torch.stack((cx, cy, left + right, top + bottom), -1)


@contextlib.contextmanager
def use_cpu_sampler(model: nn.Module, sampler: str):
    """Switch every deformable attention of ``model`` to ``sampler``
    (a key of :data:`CPU_SAMPLERS`) inside the ``with`` block.

    ``'grid_sample'`` (mmcv's fallback) is the path that tracers and ONNX
    export see as standard ops (``GridSample``); the sparse sampler is a
    custom autograd function with a sparse product that neither can
    trace.
    """
    if sampler not in CPU_SAMPLERS:
        raise ValueError(f'sampler must be one of {sorted(CPU_SAMPLERS)}, '
                         f'got {sampler!r}')
    modules = [m for m in model.modules() if hasattr(m, 'cpu_sampler')]
    saved = [m.cpu_sampler for m in modules]
    for module in modules:
        module.cpu_sampler = sampler
    try:
        yield
    finally:
        for module, previous in zip(modules, saved):
            module.cpu_sampler = previous


@MODELS.register_module()
class MonoDGPBoxAwareDeformableAttention(MultiScaleDeformableAttention):
    """mmcv ``MultiScaleDeformableAttention`` with MonoDGP's 6-D reference.

    A reference with last dimension 6 (cx3d, cy3d, l, r, t, b) scales the
    sampling offsets by half the 2D box size around the projected 3D
    centre (MonoDGP, https://arxiv.org/abs/2410.19590, official code
    https://github.com/PuFanqi23/MonoDGP). 2-D and 4-D references behave as
    in mmcv. Parameters and their names are mmcv's.

    Args:
        cpu_sampler (str): CPU implementation of the sampling, a key of
            :data:`CPU_SAMPLERS`: ``'sparse'`` (one CSR x dense product) or
            ``'grid_sample'`` (mmcv's fallback). Both compute the same
            values up to float rounding; CUDA tensors always use mmcv's
            kernel (:meth:`sample` chooses).
        **kwargs: Arguments of mmcv's ``MultiScaleDeformableAttention``.
    """

    def __init__(self, *args, cpu_sampler: str = 'sparse', **kwargs):
        if cpu_sampler not in CPU_SAMPLERS:
            raise ValueError(f'cpu_sampler must be one of '
                             f'{sorted(CPU_SAMPLERS)}, got {cpu_sampler!r}')
        super().__init__(*args, **kwargs)
        self.cpu_sampler = cpu_sampler

    def sampling_locations(self, query: Tensor,
                           reference_points: Tensor,
                           spatial_shapes: Tensor) -> Tensor:
        """Normalised sampling locations.

        Under bf16 autocast the offset projection runs in bfloat16 (a
        relative error of 2^-9 of an offset, a few pixels) and the
        location arithmetic in float32 (:meth:`offset_locations`).

        Args:
            query (Tensor): Has shape (bs, num_queries, embed_dims), query
                position already added.
            reference_points (Tensor): Has shape (bs, num_queries,
                num_levels, 2 | 4 | 6).
            spatial_shapes (Tensor): (H, W) per level, (num_levels, 2).

        Returns:
            Tensor: Has shape (bs, num_queries, num_heads, num_levels,
            num_points, 2).
        """
        bs, num_queries, _ = query.shape
        offsets = self.sampling_offsets(query).view(
            bs, num_queries, self.num_heads, self.num_levels,
            self.num_points, 2)
        return float32(self.offset_locations, offsets, reference_points,
                       spatial_shapes)

    def offset_locations(self, offsets: Tensor, reference_points: Tensor,
                         spatial_shapes: Tensor) -> Tensor:
        """Reference plus scaled offsets (see :meth:`sampling_locations`).

        Args:
            offsets (Tensor): Has shape (bs, num_queries, num_heads,
                num_levels, num_points, 2).
            reference_points (Tensor): Has shape (bs, num_queries,
                num_levels, 2 | 4 | 6).
            spatial_shapes (Tensor): (H, W) per level, (num_levels, 2).

        Returns:
            Tensor: The shape of ``offsets``.
        """
        if reference_points.shape[-1] == 6:
            reference_points = box6d_to_sampling_box(reference_points)
        if reference_points.shape[-1] == 2:
            # (W, H) per level in the offsets' dtype over (heads, levels,
            # points, 2): long elementwise loops, no integer promotion
            normalizer = spatial_shapes.flip(-1).to(offsets.dtype)[
                None, :, None].expand(offsets.shape[2:]).contiguous()
            # expanded: a same-shape add in an exported graph (ONNX
            # Runtime's broadcast of a trailing (x, y) pair is slow)
            return reference_points[:, :, None, :, None, :].expand_as(
                offsets) + offsets / normalizer
        if reference_points.shape[-1] == 4:
            return reference_points[:, :, None, :, None, :2] \
                + offsets / self.num_points \
                * reference_points[:, :, None, :, None, 2:] * 0.5
        raise ValueError('reference_points must end in 2, 4 or 6 values, '
                         f'got shape {tuple(reference_points.shape)}')

    def sample(self, value: Tensor, spatial_shapes: Tensor,
               level_start_index: Tensor, locations: Tensor,
               weights: Tensor) -> Tensor:
        """Bilinear sampling weighted by the attention weights: mmcv's
        CUDA kernel for CUDA tensors, else the ``cpu_sampler``; the one
        place the sampling is chosen (``use_cpu_sampler`` switches the
        CPU one, e.g. for tracing).

        Args:
            value (Tensor): From :meth:`project_value`: (bs, num_keys,
                num_heads, head_dims).
            spatial_shapes (Tensor): (H, W) per level, (num_levels, 2).
            level_start_index (Tensor): First key of each level.
            locations (Tensor): From :meth:`sampling_locations`.
            weights (Tensor): Has shape (bs, num_queries, num_heads,
                num_levels, num_points).

        Returns:
            Tensor: Has shape (bs, num_queries, num_heads * head_dims).
        """
        if IS_CUDA_AVAILABLE and value.is_cuda:
            return MultiScaleDeformableAttnFunction.apply(
                value, spatial_shapes, level_start_index, locations, weights,
                self.im2col_step)
        return CPU_SAMPLERS[self.cpu_sampler](value, spatial_shapes,
                                              locations, weights)

    def project_value(self, value: Tensor,
                      key_padding_mask: Tensor = None) -> Tensor:
        """The projected value, split into heads.

        Args:
            value (Tensor): Has shape (bs, num_keys, embed_dims).
            key_padding_mask (Tensor, optional): (bs, num_keys), True at
                padding (its values become zero).

        Returns:
            Tensor: (bs, num_keys, num_heads, head_dims).
        """
        bs, num_keys, _ = value.shape
        value = self.value_proj(value)
        if key_padding_mask is not None:  # in place: value_proj's output
            value.masked_fill_(key_padding_mask[..., None], 0.0)
        return value.view(bs, num_keys, self.num_heads, -1)

    def forward(self,
                query: Tensor,
                key: Tensor = None,
                value: Tensor = None,
                identity: Tensor = None,
                query_pos: Tensor = None,
                key_padding_mask: Tensor = None,
                reference_points: Tensor = None,
                spatial_shapes: Tensor = None,
                level_start_index: Tensor = None,
                **kwargs) -> Tensor:
        """Same arguments and result as mmcv's ``forward``;
        ``reference_points`` may have shape (bs, num_queries, num_levels,
        6)."""
        value = query if value is None else value
        identity = query if identity is None else identity
        if query_pos is not None:
            query = query + query_pos
        if not self.batch_first:
            query, value = query.transpose(0, 1), value.transpose(0, 1)
        bs, num_queries, _ = query.shape
        num_keys = value.shape[1]
        if not spatial_shapes.is_cuda:  # free on the host only
            assert int((spatial_shapes[:, 0] * spatial_shapes[:, 1]).sum()) \
                == num_keys, 'spatial_shapes do not add up to the value length'
        value = self.project_value(value, key_padding_mask)
        logits = self.attention_weights(query).view(
            bs, num_queries, self.num_heads,
            self.num_levels * self.num_points)
        # float32 under bf16 autocast: the softmax, the locations and the
        # bilinear sampling (see precision.py)
        weights = float32(torch.softmax, logits, -1).view(
            bs, num_queries, self.num_heads, self.num_levels,
            self.num_points)
        locations = self.sampling_locations(query, reference_points,
                                            spatial_shapes)
        output = float32(self.sample, value, spatial_shapes,
                         level_start_index, locations, weights)
        output = self.output_proj(output)
        if not self.batch_first:
            output = output.transpose(0, 1)
        return self.dropout(output) + identity
