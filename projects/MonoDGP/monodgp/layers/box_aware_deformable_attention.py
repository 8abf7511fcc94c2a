# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Deformable attention sampled around a 6-D (projected centre + box) ref.

Modified from mmcv 2.1.0 ``mmcv/ops/multi_scale_deform_attn.py``: only the
sampling locations differ, mmcv's CUDA kernel and its PyTorch CPU fallback
are reused unchanged.
"""
import torch
from mmcv.ops import MultiScaleDeformableAttention
from mmdet3d.registry import MODELS
from torch import Tensor

__all__ = ['BoxAwareDeformableAttention', 'box6d_to_sampling_box']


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


@MODELS.register_module()
class BoxAwareDeformableAttention(MultiScaleDeformableAttention):
    """mmcv ``MultiScaleDeformableAttention`` with MonoDGP's 6-D reference.

    A reference with last dimension 6 (cx3d, cy3d, l, r, t, b) scales the
    sampling offsets by half the 2D box size around the projected 3D
    centre (MonoDGP, https://arxiv.org/abs/2410.19590, official code
    https://github.com/PuFanqi23/MonoDGP). 2-D and 4-D references behave as
    in mmcv. Parameters and their names are mmcv's.
    """

    def forward(self, *args, reference_points: Tensor = None, **kwargs):
        """Same arguments as mmcv's; ``reference_points`` may have shape
        (bs, num_queries, num_levels, 6)."""
        if reference_points is not None and reference_points.shape[-1] == 6:
            reference_points = box6d_to_sampling_box(reference_points)
        return super().forward(
            *args, reference_points=reference_points, **kwargs)
