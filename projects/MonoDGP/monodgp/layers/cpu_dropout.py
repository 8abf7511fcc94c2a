# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Dropout on CPU with masks drawn by numpy's PCG64.

torch's CPU ``bernoulli_`` draws one Mersenne-Twister number per element on
one thread, and ``F.dropout`` then multiplies by a float mask it keeps for
the backward. Here a mask is 32-bit PCG64 integers compared with a
threshold, and the saved mask is boolean. Each mask's PCG64 seed is drawn
from torch's default generator, so ``torch.manual_seed`` still fixes every
mask. The drop probability is ``p`` rounded to a multiple of 2**-32, and
the kept values are scaled by the inverse of the keep probability, so the
expectation is unchanged. Other devices keep torch's dropout.
"""
import math

import numpy as np
import torch
import torch.nn.functional as F
from torch import Tensor, nn

__all__ = [
    'CPU_DROPOUTS', 'PCG64Dropout', 'dropout', 'drop', 'keep_mask',
    'use_cpu_dropout'
]

#: ``cpu_dropout`` names: masks by numpy's PCG64 or by torch's bernoulli_.
CPU_DROPOUTS = ('pcg64', 'torch')

_LEVELS = 1 << 32


def keep_mask(shape, p: float) -> tuple:
    """A random keep mask on CPU.

    Args:
        shape (tuple): Shape of the mask.
        p (float): Drop probability in (0, 1).

    Returns:
        tuple: ``(mask, scale)``: a bool tensor of ``shape``, True where an
        element is kept, and the inverse of the keep probability.
    """
    threshold = _LEVELS - round(p * _LEVELS)
    if not 0 < threshold < _LEVELS:
        raise ValueError(f'dropout p={p} is 0 or 1 at a resolution of '
                         f'2**-32')
    seed = int(torch.randint(0, 2**62, ()))
    draws = np.random.Generator(np.random.PCG64(seed)).integers(
        0, _LEVELS, size=math.prod(shape), dtype=np.uint32)
    mask = torch.from_numpy(draws < threshold).view(shape)
    return mask, _LEVELS / threshold


def dropout(x: Tensor, p: float, training: bool,
            masks: str = 'pcg64') -> Tensor:
    """``F.dropout(x, p, training)``, with :func:`keep_mask` masks for CPU
    tensors when ``masks='pcg64'``."""
    if (masks == 'torch' or not training or not 0 < p < 1
            or x.device.type != 'cpu'):
        return F.dropout(x, p, training)
    dropped, scale = drop(x, p)
    return dropped.mul_(scale)


def drop(x: Tensor, p: float) -> tuple:
    """``x`` with the elements that a :func:`keep_mask` drops set to zero,
    not yet scaled.

    Returns:
        tuple: ``(dropped, scale)``: the caller multiplies ``dropped``, or
        a linear function of it (e.g. a product with attention
        probabilities), by ``scale``.
    """
    mask, scale = keep_mask(x.shape, p)
    return torch.where(mask, x, 0), scale


class PCG64Dropout(nn.Dropout):
    """``nn.Dropout`` through :func:`dropout`; same arguments."""

    def forward(self, x: Tensor) -> Tensor:
        if self.inplace:
            return super().forward(x)
        return dropout(x, self.p, self.training)


def use_cpu_dropout(model: nn.Module, masks: str) -> nn.Module:
    """Set how the dropout layers of ``model`` draw their masks on CPU.

    ``'pcg64'`` makes every ``nn.Dropout`` (and subclass that keeps its
    ``forward``) a :class:`PCG64Dropout` and lets
    attention modules with a ``cpu_dropout`` attribute (such as
    ``AttentionOutputOnly``) drop their attention probabilities the same
    way; ``'torch'`` undoes it. In place; nothing holds parameters.
    """
    if masks not in CPU_DROPOUTS:
        raise ValueError(
            f'cpu_dropout must be one of {CPU_DROPOUTS}, got {masks!r}')
    for child in model.modules():
        if type(child) is PCG64Dropout and masks == 'torch':
            child.__class__ = child.torch_class
        elif (masks == 'pcg64' and isinstance(child, nn.Dropout)
              and type(child).forward is nn.Dropout.forward):
            # nn.Dropout or a subclass that only renames its arguments
            # (mmcv's Dropout)
            child.torch_class, child.__class__ = type(child), PCG64Dropout
        if hasattr(child, 'cpu_dropout'):
            child.cpu_dropout = masks
    return model
