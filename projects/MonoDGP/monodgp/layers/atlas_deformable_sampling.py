# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Multi-scale deformable attention as a single ``grid_sample``.

mmcv's PyTorch fallback samples each level with its own ``grid_sample``
and stacks the samples along a short inner axis: in an exported graph
that is one ``GridSample`` per level and a ``Concat`` that the runtimes'
kernels copy element by element (OpenVINO's reference ``Concat`` took ~9 %
of the graph's time). Here the levels' maps, each inside the zero border
of the sparse sampler (:func:`padded_layout`), are stacked into one
"atlas" map, and every sampling location is moved to its level's place in
it, clamped to the border first: one ``GridSample`` samples all levels and
the attention weights reduce its output directly. Same values as mmcv's
fallback (bilinear, zero padding, ``align_corners=False``) up to float
rounding of the moved coordinates; standard ops only (ONNX ``GridSample``,
opset 16+), which is why the export uses it.

The maps are channel-first, (bs * heads, head_dims, height, width), which
is the layout of a value projection written as ``weight @ value^T``
(:func:`multi_scale_deformable_attn_atlas_channels_first`): the graph
then has no ``Transpose`` of the projected value, which both runtimes
would run as a copy of its own. The samples are laid out (points, queries), so
the weighted sum reduces over an outer axis.
"""
import torch
import torch.nn.functional as F
from torch import Tensor

from .sparse_deformable_sampling import (PAD_AFTER, PAD_BEFORE,
                                         bordered_coords, level_sizes,
                                         padded_layout)

__all__ = ['multi_scale_deformable_attn_atlas',
           'multi_scale_deformable_attn_atlas_channels_first']


def _atlas(value: Tensor, shapes, num_heads: int) -> Tensor:
    """Every level's bordered map, stacked along the height.

    Args:
        value (Tensor): Has shape (bs, num_heads * head_dims, num_keys).
        shapes (list[tuple[int, int]]): (H, W) of each level.
        num_heads (int): Attention heads.

    Returns:
        Tensor: Has shape (bs * num_heads, head_dims, sum of (H + 3),
        max of (W + 3)); level l starts at row ``sum of (H + 3)`` of the
        levels before it, at column 0.
    """
    bs, channels, _ = value.shape
    _, widths, _ = padded_layout(shapes)
    atlas_width = max(widths)
    tiles = []
    for level, (h, w) in zip(value.split([h * w for h, w in shapes], 2),
                             shapes):
        # (width, height) padding of the last two axes
        tiles.append(F.pad(level.reshape(bs, channels, h, w),
                           (PAD_BEFORE, atlas_width - w - PAD_BEFORE,
                            PAD_BEFORE, PAD_AFTER)))
    atlas = torch.cat(tiles, 2)
    return atlas.reshape(bs * num_heads, channels // num_heads,
                         *atlas.shape[-2:])


def multi_scale_deformable_attn_atlas_channels_first(
        value: Tensor, num_heads: int, value_spatial_shapes: Tensor,
        sampling_locations: Tensor, attention_weights: Tensor) -> Tensor:
    """:func:`multi_scale_deformable_attn_atlas` of a channel-first value.

    Args:
        value (Tensor): Has shape (bs, num_heads * head_dims, num_keys).
        num_heads (int): Attention heads.
        value_spatial_shapes (Tensor): (H, W) per level, (num_levels, 2).
        sampling_locations (Tensor): Normalised, (bs, num_queries,
            num_heads, num_levels, num_points, 2).
        attention_weights (Tensor): Has shape (bs, num_queries, num_heads,
            num_levels, num_points).

    Returns:
        Tensor: Has shape (bs, num_queries, num_heads * head_dims).
    """
    bs, channels, _ = value.shape
    _, num_queries, _, num_levels, num_points, _ = sampling_locations.shape
    shapes = [(int(h), int(w)) for h, w in value_spatial_shapes.tolist()]
    atlas = _atlas(value, shapes, num_heads)
    atlas_height, atlas_width = atlas.shape[-2:]
    heights, _, _ = padded_layout(shapes)
    dtype, device = sampling_locations.dtype, value.device
    points = (num_heads, num_levels, num_points)
    coord, clamped = bordered_coords(
        sampling_locations, level_sizes(shapes, points, dtype, device))
    # + coord * 0: NaN for a NaN / infinite location (as mmcv's output),
    # which the clamp alone would turn into a border pixel
    clamped = clamped + coord * 0
    # atlas pixel (x, y + first row of the level) to grid_sample's
    # normalised coordinate: (pixel + 0.5) * 2 / size - 1
    # (the operands of the affine map over a whole (heads, levels, points,
    # 2) block: same-shape operations in an exported graph, which ONNX
    # Runtime runs far faster than a broadcast of a trailing pair)
    first_rows = [sum(heights[:i]) for i in range(num_levels)]
    scale = torch.tensor([2.0 / atlas_width, 2.0 / atlas_height],
                         dtype=dtype, device=device)
    shift = torch.tensor([[0.5, row + 0.5] for row in first_rows],
                         dtype=dtype, device=device).view(
                             1, num_levels, 1, 2) * scale - 1
    shape = (num_heads, num_levels, num_points, 2)
    grid = clamped * scale.expand(shape).contiguous() + shift.expand(
        shape).contiguous()
    # (bs * heads, levels * points, queries, 2)
    grid = grid.permute(0, 2, 3, 4, 1, 5).reshape(
        bs * num_heads, num_levels * num_points, num_queries, 2)
    samples = F.grid_sample(atlas, grid.to(atlas.dtype), mode='bilinear',
                            padding_mode='zeros', align_corners=False)
    weights = attention_weights.permute(0, 2, 3, 4, 1).reshape(
        bs * num_heads, 1, num_levels * num_points, num_queries)
    output = (samples * weights).sum(2)  # (bs * heads, dims, queries)
    return output.view(bs, channels, num_queries).transpose(1, 2)


def multi_scale_deformable_attn_atlas(value: Tensor,
                                      value_spatial_shapes: Tensor,
                                      sampling_locations: Tensor,
                                      attention_weights: Tensor) -> Tensor:
    """Drop-in for mmcv's ``multi_scale_deformable_attn_pytorch``: the
    arguments and result of :func:`multi_scale_deformable_attn_sparse`
    (value (bs, num_keys, num_heads, head_dims), locations and weights per
    (query, head, level, point); result (bs, num_queries,
    num_heads * head_dims))."""
    return multi_scale_deformable_attn_atlas_channels_first(
        value.flatten(2).transpose(1, 2), value.shape[2],
        value_spatial_shapes, sampling_locations, attention_weights)
