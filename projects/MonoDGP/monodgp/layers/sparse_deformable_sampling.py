# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Multi-scale deformable attention on CPU as one sparse matrix product.

mmcv 2.1.0 has no CPU kernel for deformable attention; its PyTorch fallback
(``multi_scale_deformable_attn_pytorch``) runs ``grid_sample`` level by
level, stacks the samples and reduces them with the attention weights, a
large share of MonoDGP's CPU inference time. Here the bilinear
corner weights times the attention weights form a sparse matrix ``A`` of
shape (bs * num_queries * num_heads, bs * num_keys * num_heads) with exactly
``num_levels * num_points * 4`` entries per row, so the whole sampling and
weighted sum is one CSR x dense product ``A @ value``; ``value`` gets a
zero border per level first, so that every corner is a valid column and
the zero padding needs no per-corner mask. Same inputs, same
outputs as mmcv's fallback (bilinear, zero padding, ``align_corners=False``)
up to float rounding; gradients for value, sampling locations and attention
weights are provided.
"""
import warnings
from typing import Tuple

import torch
from torch import Tensor
from torch.autograd import Function

__all__ = ['multi_scale_deformable_attn_sparse', 'padded_layout',
           'bordered_coords', 'level_sizes', 'PAD_BEFORE', 'PAD_AFTER']

#: CSR indices are int32 (what MKL's sparse product takes) below this.
_INT32_LIMIT = 2**31
#: Zero border of every level's map, in pixels, before and after each
#: axis: any bilinear corner of a coordinate clamped to [-1, size] lands
#: in the padded map, and a corner outside the map reads a zero, so no
#: mask or index clamp per corner is needed (zero padding, as grid_sample).
PAD_BEFORE, PAD_AFTER = 1, 2


def padded_layout(shapes) -> Tuple[list, list, list]:
    """Where each level's bordered map lies in the padded value.

    Args:
        shapes (list[tuple[int, int]]): (H, W) of each level.

    Returns:
        tuple[list[int]]: Padded (H + 3, W + 3) sizes as ``heights``,
        ``widths`` and the first padded key of each level, ``starts``.
    """
    border = PAD_BEFORE + PAD_AFTER
    heights = [h + border for h, _ in shapes]
    widths = [w + border for _, w in shapes]
    areas = [h * w for h, w in zip(heights, widths)]
    return heights, widths, [sum(areas[:i]) for i in range(len(areas))]


def _level_views(padded: Tensor, shapes):
    """Each level's bordered map in ``padded`` and its inner part.

    Args:
        padded (Tensor): (bs, num_padded_keys, num_heads, head_dims).
        shapes (list[tuple[int, int]]): (H, W) of each level.

    Yields:
        tuple: ``(view, inner_y, inner_x)``: the level's (bs, H + 3, W + 3,
        num_heads, head_dims) view and the slices of its unpadded map.
    """
    bs, _, num_heads, head_dims = padded.shape
    for (h, w), ph, pw, start in zip(shapes, *padded_layout(shapes)):
        view = padded[:, start:start + ph * pw].view(bs, ph, pw, num_heads,
                                                     head_dims)
        yield view, slice(PAD_BEFORE, PAD_BEFORE + h), slice(
            PAD_BEFORE, PAD_BEFORE + w)


class _PaddedValue(Function):
    """``value`` with a zero border around every level's map.

    A function of its own so that autograd sees one op: the in-place
    writes of the forward, tracked, would each copy the whole padded
    gradient in the backward; here the backward reads the inner parts
    once.
    """

    @staticmethod
    def forward(ctx, value: Tensor, shapes) -> Tensor:
        """(bs, num_keys, num_heads, head_dims) to (bs, num_padded_keys,
        num_heads, head_dims), level by level, each (H + 3) x (W + 3)
        row-major."""
        ctx.shapes = shapes
        bs, _, num_heads, head_dims = value.shape
        heights, widths, starts = padded_layout(shapes)
        # one copy of value and zeros on the borders only (F.pad + cat
        # would write every element three times)
        padded = value.new_empty(bs, starts[-1] + heights[-1] * widths[-1],
                                 num_heads, head_dims)
        levels = value.split([h * w for h, w in shapes], dim=1)
        for level, (h, w), (view, inner_y, inner_x) in zip(
                levels, shapes, _level_views(padded, shapes)):
            view[:, :PAD_BEFORE] = 0
            view[:, inner_y.stop:] = 0
            view[:, inner_y, :PAD_BEFORE] = 0
            view[:, inner_y, inner_x.stop:] = 0
            view[:, inner_y, inner_x] = level.view(bs, h, w, num_heads,
                                                   head_dims)
        return padded

    @staticmethod
    def backward(ctx, grad_padded: Tensor):
        bs, _, num_heads, head_dims = grad_padded.shape
        grads = [
            view[:, inner_y, inner_x].reshape(bs, -1, num_heads, head_dims)
            for view, inner_y, inner_x in _level_views(grad_padded,
                                                       ctx.shapes)
        ]
        return torch.cat(grads, 1), None


def level_sizes(shapes, points: Tuple[int, int, int], dtype: torch.dtype,
                device: torch.device) -> Tensor:
    """Pixels (W, H) of each level over a (heads, levels, points) block.

    Returns:
        Tensor: Has shape (num_heads, num_levels, num_points, 2),
        contiguous (a full operand keeps the elementwise loops long).
    """
    num_heads, num_levels, num_points = points
    return torch.tensor([[w, h] for h, w in shapes], dtype=dtype,
                        device=device).view(1, num_levels, 1, 2).expand(
                            num_heads, num_levels, num_points,
                            2).contiguous()


def bordered_coords(locations: Tensor,
                    size: Tensor) -> Tuple[Tensor, Tensor]:
    """Pixel coordinates in a level's bordered map, as is and clamped.

    Args:
        locations (Tensor): Normalised coordinates, in [0, 1] inside the
            map, (..., num_heads, num_levels, num_points, 2).
        size (Tensor): Pixels (W, H) of the unpadded map of each level,
            (num_heads, num_levels, num_points, 2).

    Returns:
        tuple: ``(coord, clamped)``: the pixel coordinate (centres at
        integers, ``align_corners=False``) shifted by the border, and that
        clamped to [0, size + PAD_BEFORE]: beyond it both bilinear
        neighbours are zero, and clamping keeps them so.
    """
    coord = torch.addcmul(
        locations.new_tensor(PAD_BEFORE - 0.5), locations, size)
    return coord, torch.clamp(coord, min=torch.zeros_like(size),
                              max=size + PAD_BEFORE)


def _corners(locations: Tensor,
             size: Tensor) -> Tuple[Tensor, Tensor]:
    """Lower bilinear neighbour in the padded map and the fraction, of
    the arguments of :func:`bordered_coords`.

    Returns:
        tuple: ``(lower, frac)``: the lower neighbour's index in the padded
        map (float, integral) and the weight of the upper neighbour
        (NaN where the location is not finite, as grid_sample's output).
    """
    coord, clamped = bordered_coords(locations, size)
    lower = clamped.detach().nan_to_num(0.0).floor_()
    # + coord * 0: NaN for a NaN / infinite location, else + 0
    return lower, torch.addcmul(clamped - lower, coord,
                                coord.new_zeros(()))


def _csr(crow: Tensor, cols: Tensor, weights: Tensor, num_cols: int) -> Tensor:
    """CSR matrix without torch's once-per-process beta warning."""
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', UserWarning)
        return torch.sparse_csr_tensor(
            crow, cols, weights, size=(crow.numel() - 1, num_cols),
            check_invariants=False)


def _csr_product(matrix: Tensor, dense: Tensor) -> Tensor:
    """``matrix @ dense``, written by ``addmm`` with beta=0 into an empty
    result (``torch.sparse.mm`` zero-fills a result and copies it)."""
    out = dense.new_empty(matrix.shape[0], dense.shape[1])
    return torch.addmm(out, matrix, dense, beta=0.0, out=out)


def _corner_blocks(shapes, num_heads: int) -> tuple:
    """Column offsets of the four bilinear corners, level by level.

    Returns:
        tuple: ``(begin, end, offsets)`` per level: the level's columns in
        one sample's share of the padded value, ``[begin, end)``, and the
        column offsets of corners (y, x) = 00, 01, 10, 11 from corner 00.
    """
    blocks = []
    for ph, pw, start in zip(*padded_layout(shapes)):
        row = pw * num_heads
        blocks.append((start * num_heads, (start + ph * pw) * num_heads,
                       (0, num_heads, row, row + num_heads)))
    return tuple(blocks)


def _transposed_product(weights: Tensor, cols: Tensor, grad_out: Tensor,
                        num_cols: int, bs: int, blocks: tuple) -> Tensor:
    """``A^T @ grad_out`` for the sampling matrix ``A``.

    Every group of four entries of a row holds the bilinear corners of one
    sampling point, whose columns lie at fixed per-level offsets from the
    first corner's. So ``A^T`` is built from the first corners only (a
    stable sort of a quarter of the entries: torch's COO x dense and
    CSR.t() x dense products are single-threaded on CPU), one product per
    corner, each shifted by its corner's offset.

    Args:
        weights (Tensor): (num_rows * per_row,) values of ``A``.
        cols (Tensor): (num_rows * per_row,) their columns, corners of a
            point adjacent in the order 00, 01, 10, 11.
        grad_out (Tensor): (num_rows, head_dims).
        num_cols (int): Columns of ``A``, ``bs`` equal shares.
        bs (int): Batch size.
        blocks (tuple): Per level, see :func:`_corner_blocks`.

    Returns:
        Tensor: (num_cols, head_dims).
    """
    num_rows, head_dims = grad_out.shape
    first = cols.view(-1, 4)[:, 0]
    sorted_first, order = torch.sort(first, stable=True)
    counts = torch.bincount(sorted_first, minlength=num_cols)
    crow_t = torch.zeros(num_cols + 1, dtype=cols.dtype, device=cols.device)
    torch.cumsum(counts, 0, out=crow_t[1:])
    points_per_row = first.numel() // num_rows
    rows = (order // points_per_row).to(cols.dtype)
    # index_select copies a point's four weights as one row
    corner_weights = torch.index_select(weights.view(-1, 4), 0, order).t()
    grads = [
        _csr_product(
            _csr(crow_t, rows, corner_weights[k].contiguous(), num_rows),
            grad_out).view(bs, -1, head_dims) for k in range(4)
    ]
    grad = grads[0]
    for k in range(1, 4):
        for begin, end, offsets in blocks:
            shift = offsets[k]
            grad[:, begin + shift:end] += grads[k][:, begin:end - shift]
    return grad.view(num_cols, head_dims)


class _BilinearSparseMatmul(Function):
    """``A @ dense`` for a CSR ``A`` given by (weights, columns, row ptr),
    differentiable w.r.t. ``weights`` and ``dense``; ``A``'s entries come
    in groups of four bilinear corners (see :func:`_transposed_product`)."""

    @staticmethod
    def forward(ctx, weights: Tensor, cols: Tensor, crow: Tensor,
                dense: Tensor, bs: int, blocks: tuple) -> Tensor:
        ctx.save_for_backward(weights, cols, crow, dense)
        ctx.bs, ctx.blocks = bs, blocks
        return _csr_product(_csr(crow, cols, weights, dense.shape[0]), dense)

    @staticmethod
    def backward(ctx, grad_out: Tensor):
        weights, cols, crow, dense = ctx.saved_tensors
        grad_out = grad_out.contiguous()
        grad_weights = grad_dense = None
        if ctx.needs_input_grad[0]:
            matrix = _csr(crow, cols, weights, dense.shape[0])
            grad_weights = torch.sparse.sampled_addmm(
                matrix, grad_out, dense.t(), beta=0.0).values()
        if ctx.needs_input_grad[3]:
            grad_dense = _transposed_product(weights, cols, grad_out,
                                             dense.shape[0], ctx.bs,
                                             ctx.blocks)
        return grad_weights, None, None, grad_dense, None, None


def multi_scale_deformable_attn_sparse(value: Tensor,
                                       value_spatial_shapes: Tensor,
                                       sampling_locations: Tensor,
                                       attention_weights: Tensor) -> Tensor:
    """Drop-in for mmcv's ``multi_scale_deformable_attn_pytorch``.

    Args:
        value (Tensor): Has shape (bs, num_keys, num_heads, head_dims).
        value_spatial_shapes (Tensor): (H, W) of each level, shape
            (num_levels, 2); ``num_keys`` is the sum of H * W.
        sampling_locations (Tensor): Normalised (x, y) in [0, 1], shape
            (bs, num_queries, num_heads, num_levels, num_points, 2).
        attention_weights (Tensor): Shape
            (bs, num_queries, num_heads, num_levels, num_points).

    Returns:
        Tensor: Has shape (bs, num_queries, num_heads * head_dims).
    """
    bs, num_keys, num_heads, head_dims = value.shape
    _, num_queries, _, num_levels, num_points, _ = sampling_locations.shape
    shapes = [(int(h), int(w)) for h, w in value_spatial_shapes.tolist()]
    padded = _PaddedValue.apply(value, shapes)
    num_cols = bs * padded.shape[1] * num_heads
    per_row = num_levels * num_points * 4
    num_rows = bs * num_queries * num_heads
    int_dtype = (torch.int32 if num_rows * per_row < _INT32_LIMIT
                 and num_cols < _INT32_LIMIT else torch.int64)
    dtype, device = sampling_locations.dtype, value.device
    # per-level constants over the whole (heads, levels, points) block
    points = (num_heads, num_levels, num_points)
    size = level_sizes(shapes, points, dtype, device)
    lower, frac = _corners(sampling_locations, size)
    (x0, y0), (fx, fy) = lower.unbind(-1), frac.unbind(-1)
    # column of padded key (b, y, x, h) in padded.reshape(num_cols, .):
    # (b * padded_keys + start_l + y * padded_w_l + x) * heads + h; exact
    # in the sampling dtype (far below 2 ** 24 for any feature map)
    _, padded_w, starts = padded_layout(shapes)
    row_stride = torch.tensor(padded_w, dtype=dtype, device=device).view(
        num_levels, 1).mul(num_heads).expand(points).contiguous()
    base = (torch.arange(bs, dtype=dtype, device=device).view(
        bs, 1, 1, 1, 1) * (padded.shape[1] * num_heads) +
            torch.arange(num_heads, dtype=dtype, device=device).view(
                1, 1, num_heads, 1, 1) +
            torch.tensor(starts, dtype=dtype, device=device).view(
                1, 1, 1, num_levels, 1) * num_heads).expand(
                    bs, 1, *points).contiguous()
    col00 = torch.addcmul(base, y0, row_stride).add_(
        x0, alpha=num_heads).to(int_dtype)
    # the four corners (y, x) = 00, 01, 10, 11 of each sampling point
    blocks = _corner_blocks(shapes, num_heads)
    corner_offsets = torch.tensor(
        [offsets for _, _, offsets in blocks], dtype=int_dtype,
        device=device).view(1, num_levels, 1, 4).expand(*points, 4)
    cols = (col00.unsqueeze(-1) + corner_offsets).reshape(-1)
    weight_y1 = attention_weights * fy.to(attention_weights.dtype)
    weight_y0 = attention_weights - weight_y1
    fx = fx.to(attention_weights.dtype)
    weight_01, weight_11 = weight_y0 * fx, weight_y1 * fx
    weights = torch.stack([
        weight_y0 - weight_01, weight_01, weight_y1 - weight_11, weight_11
    ], -1).reshape(-1).to(value.dtype)
    crow = torch.arange(
        0, num_rows * per_row + 1, per_row, dtype=int_dtype, device=device)
    output = _BilinearSparseMatmul.apply(
        weights, cols, crow, padded.reshape(num_cols, head_dims), bs, blocks)
    return output.view(bs, num_queries, num_heads * head_dims)
