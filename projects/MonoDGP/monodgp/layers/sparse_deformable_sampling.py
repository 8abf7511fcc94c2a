# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Multi-scale deformable attention on CPU as one sparse matrix product.

mmcv 2.1.0 has no CPU kernel for deformable attention; its PyTorch fallback
(``multi_scale_deformable_attn_pytorch``) runs ``grid_sample`` level by
level, stacks the samples and reduces them with the attention weights. That
fallback is ~30 % of MonoDGP's CPU inference time. Here the bilinear
corner weights times the attention weights form a sparse matrix ``A`` of
shape (bs * num_queries * num_heads, bs * num_keys * num_heads) with exactly
``num_levels * num_points * 4`` entries per row, so the whole sampling and
weighted sum is one CSR x dense product ``A @ value``. Same inputs, same
outputs as mmcv's fallback (bilinear, zero padding, ``align_corners=False``)
up to float rounding; gradients for value, sampling locations and attention
weights are provided.
"""
import warnings
from typing import Tuple

import torch
from torch import Tensor
from torch.autograd import Function

__all__ = ['multi_scale_deformable_attn_sparse']

#: largest integer a float32 represents exactly; column ids are built in
#: the sampling dtype and must stay below it.
_FLOAT32_EXACT_INT = 2**24
#: CSR indices are int32 (what MKL's sparse product takes) below this.
_INT32_LIMIT = 2**31


def _bilinear_axis(coord: Tensor,
                   size: Tensor) -> Tuple[Tuple[Tensor, Tensor], Tuple[
                       Tensor, Tensor]]:
    """Both bilinear neighbours of pixel coordinates along one axis.

    Args:
        coord (Tensor): Pixel coordinates (pixel centres at integers).
        size (Tensor): Number of pixels, broadcastable to ``coord``.

    Returns:
        tuple: ``(w0, w1), (i0, i1)``: the weights of the lower and upper
        neighbour (0 where the neighbour is outside the map: zero padding)
        and their indices clamped into the map.
    """
    lower = coord.detach().floor()
    frac = coord - lower
    last = size - 1
    w0 = (1 - frac) * ((lower >= 0) & (lower <= last))
    w1 = frac * ((lower >= -1) & (lower < last))
    # a NaN coordinate keeps its NaN weight (as grid_sample's output) but
    # must not become an out-of-range index
    lower = lower.nan_to_num(0.0)
    i0 = lower.clamp_min(0).minimum(last)
    i1 = (lower + 1).clamp_min(0).minimum(last)
    return (w0, w1), (i0, i1)


def _csr(crow: Tensor, cols: Tensor, weights: Tensor, num_cols: int) -> Tensor:
    """CSR matrix without torch's once-per-process beta warning."""
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', UserWarning)
        return torch.sparse_csr_tensor(
            crow, cols, weights, size=(crow.numel() - 1, num_cols),
            check_invariants=False)


class _RowSparseMatmul(Function):
    """``A @ dense`` for a CSR ``A`` given by (weights, columns, row ptr),
    differentiable w.r.t. ``weights`` and ``dense``."""

    @staticmethod
    def forward(ctx, weights: Tensor, cols: Tensor, crow: Tensor,
                dense: Tensor) -> Tensor:
        ctx.save_for_backward(weights, cols, crow, dense)
        matrix = _csr(crow, cols, weights, dense.shape[0])
        return torch.sparse.mm(matrix, dense)

    @staticmethod
    def backward(ctx, grad_out: Tensor):
        weights, cols, crow, dense = ctx.saved_tensors
        grad_out = grad_out.contiguous()
        num_rows = crow.numel() - 1
        grad_weights = grad_dense = None
        if ctx.needs_input_grad[0]:
            matrix = _csr(crow, cols, weights, dense.shape[0])
            grad_weights = torch.sparse.sampled_addmm(
                matrix, grad_out, dense.t(), beta=0.0).values()
        if ctx.needs_input_grad[3]:
            # A^T in CSR form: a stable sort by column (COO x dense and
            # CSR.t() x dense products are single-threaded and 2-3x slower)
            sorted_cols, order = torch.sort(cols, stable=True)
            counts = torch.bincount(sorted_cols, minlength=dense.shape[0])
            crow_t = torch.zeros(
                dense.shape[0] + 1, dtype=cols.dtype, device=cols.device)
            torch.cumsum(counts, 0, out=crow_t[1:])
            per_row = weights.numel() // num_rows
            transposed = _csr(crow_t, (order // per_row).to(cols.dtype),
                              weights[order], num_rows)
            grad_dense = torch.sparse.mm(transposed, grad_out)
        return grad_weights, None, None, grad_dense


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
    num_cols = bs * num_keys * num_heads
    index_dtype = (
        sampling_locations.dtype
        if num_cols < _FLOAT32_EXACT_INT else torch.float64)
    locations = sampling_locations.to(index_dtype)
    shapes = value_spatial_shapes.to(index_dtype)
    heights = shapes[:, 0].view(num_levels, 1)
    widths = shapes[:, 1].view(num_levels, 1)
    areas = shapes[:, 0] * shapes[:, 1]
    starts = areas.cumsum(0) - areas
    (wx, ix) = _bilinear_axis(locations[..., 0] * widths - 0.5, widths)
    (wy, iy) = _bilinear_axis(locations[..., 1] * heights - 0.5, heights)
    # column of key (b, k, h) in value.reshape(bs * num_keys * num_heads, .)
    batch_head = (
        torch.arange(bs, dtype=index_dtype, device=value.device).view(
            bs, 1, 1) * (num_keys * num_heads) +
        torch.arange(num_heads, dtype=index_dtype, device=value.device).view(
            1, 1, num_heads)).view(bs, 1, num_heads, 1, 1)
    cols, weights = [], []
    for k in range(2):
        row_start = (iy[k] * widths + starts.view(num_levels, 1)) * num_heads
        row_start = row_start + batch_head
        row_weight = wy[k] * attention_weights
        for j in range(2):
            cols.append(row_start + ix[j] * num_heads)
            weights.append(row_weight * wx[j].to(row_weight.dtype))
    per_row = num_levels * num_points * 4
    num_rows = bs * num_queries * num_heads
    int_dtype = (torch.int32 if num_rows * per_row < _INT32_LIMIT
                 and num_cols < _INT32_LIMIT else torch.int64)
    cols = torch.stack(cols, -1).reshape(-1).to(int_dtype)
    weights = torch.stack(weights, -1).reshape(-1).to(value.dtype)
    crow = torch.arange(
        0, num_rows * per_row + 1, per_row, dtype=int_dtype,
        device=value.device)
    output = _RowSparseMatmul.apply(weights, cols, crow,
                                    value.reshape(num_cols, head_dims))
    return output.view(bs, num_queries, num_heads * head_dims)
