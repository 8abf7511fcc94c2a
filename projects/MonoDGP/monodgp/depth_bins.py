# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Linear-increasing discretisation (LID) of depth, as MonoDETR / MonoDGP.

The ``num_bins`` bins cover ``[depth_min, depth_max]``, bin ``i`` being
``i + 1`` times as wide as bin 0; one more bin stands for "out of range".
Shared by the depth predictor (bin centres of its weighted depth) and the
depth-map loss (bin index of each target depth).
"""
import torch
from torch import Tensor

__all__ = ['lid_bin_values', 'lid_bin_indices']


def _first_bin_width(num_bins: int, depth_min: float,
                     depth_max: float) -> float:
    """Width of bin 0; bin ``i`` is ``i + 1`` times as wide."""
    return 2 * (depth_max - depth_min) / (num_bins * (1 + num_bins))


def lid_bin_values(num_bins: int, depth_min: float,
                   depth_max: float) -> Tensor:
    """Centres of linear-increasing depth bins plus the out-of-range bin.

    Args:
        num_bins (int): Number of LID bins.
        depth_min (float): Smallest depth.
        depth_max (float): Largest depth; also the value of the extra bin.

    Returns:
        Tensor: Has shape (num_bins + 1, ).
    """
    bin_size = _first_bin_width(num_bins, depth_min, depth_max)
    index = torch.linspace(0, num_bins - 1, num_bins)
    values = (index + 0.5).pow(2) * bin_size / 2 - bin_size / 8 + depth_min
    return torch.cat([values, values.new_tensor([depth_max])])


def lid_bin_indices(depth: Tensor, num_bins: int, depth_min: float,
                    depth_max: float) -> Tensor:
    """LID bin index of each depth; out of range (and 0 = no object) gives
    ``num_bins``.

    Args:
        depth (Tensor): Depths of any shape.
        num_bins (int): Number of LID bins.
        depth_min (float): Smallest depth.
        depth_max (float): Largest depth.

    Returns:
        Tensor: int64 indices of the same shape, in [0, num_bins].
    """
    bin_size = _first_bin_width(num_bins, depth_min, depth_max)
    index = -0.5 + 0.5 * torch.sqrt(1 + 8 * (depth - depth_min) / bin_size)
    invalid = (index < 0) | (index > num_bins) | ~torch.isfinite(index)
    return index.masked_fill(invalid, num_bins).long()
