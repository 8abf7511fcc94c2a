# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Weights that both sides of a parity check make from names alone.

The committed golden file of ``record_golden.py`` holds no weights (a
ResNet-50 alone is 94 MB): it names every official tensor with its shape
and kind, and both the official recorder and the plugin's test fill them
with :func:`fixed_tensor`, values of a counter-based generator
(splitmix64 of the name's CRC and the element index, integer arithmetic in
numpy), the same on every machine, numpy and torch version. Scales keep
the network sane: weights ``sqrt(3 / fan_in)``, norm weights near 1,
running variances positive. :func:`normalise` makes the network input of
the golden's uint8 frame on both sides. Imports numpy and torch only (it
runs in the official venv).
"""
import zlib

import numpy as np
import torch

__all__ = ['KINDS', 'tensor_kind', 'fixed_tensor', 'normalise']

#: What a tensor is, for its scale.
KINDS = ('weight', 'bias', 'norm_weight', 'norm_bias', 'running_mean',
         'running_var', 'offset_bias', 'keep')
_GOLDEN = np.uint64(0x9E3779B97F4A7C15)


def _uniform(key: str, count: int) -> np.ndarray:
    """``count`` float64 in [-1, 1) from ``key`` (splitmix64)."""
    index = np.arange(1, count + 1, dtype=np.uint64)
    with np.errstate(over='ignore'):  # the arithmetic is modulo 2**64
        return _mix(np.uint64(zlib.crc32(key.encode())) * _GOLDEN +
                    index * _GOLDEN)


def _mix(z: np.ndarray) -> np.ndarray:
    """splitmix64's finaliser, as float64 in [-1, 1)."""
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    z = z ^ (z >> np.uint64(31))
    return (z >> np.uint64(11)).astype(np.float64) * 2.0**-52 - 1.0


def tensor_kind(name: str, tensor: torch.Tensor, module_type: str) -> str:
    """The kind of ``module.name`` of a module of ``module_type``."""
    leaf = name.rsplit('.', 1)[-1]
    if not tensor.is_floating_point() or name.endswith('depth_bin_values'):
        return 'keep'  # counters, the fixed LID bin centres
    if leaf in ('running_mean', 'running_var'):
        return leaf
    if 'Norm' in module_type and leaf in ('weight', 'bias'):
        return f'norm_{leaf}'
    if name.endswith('sampling_offsets.bias'):
        return 'offset_bias'
    return 'weight' if tensor.dim() > 1 else 'bias'


def fixed_tensor(name: str, shape, kind: str) -> torch.Tensor:
    """The float32 values of tensor ``name`` (not for kind ``'keep'``)."""
    count = int(np.prod(shape)) if len(shape) else 1
    u = _uniform(name, count)
    if kind == 'weight':
        fan_in = int(np.prod(shape[1:])) if len(shape) > 1 else 1
        values = u * np.sqrt(3.0 / fan_in)
    elif kind == 'norm_weight':
        values = 1.0 + 0.2 * u
    elif kind == 'running_var':
        values = 1.0 + 0.5 * u
    elif kind == 'offset_bias':
        values = 2.0 * u  # sampling points spread around the reference
    else:  # bias, norm_bias, running_mean
        values = 0.1 * u
    return torch.from_numpy(values.astype(np.float32).reshape(shape))


#: The official dataset's normalisation (RGB / 255, ImageNet mean / std).
MEAN = np.array([0.485, 0.456, 0.406], np.float32)
STD = np.array([0.229, 0.224, 0.225], np.float32)


def normalise(rgb: np.ndarray) -> torch.Tensor:
    """An (H, W, 3) uint8 RGB image as the official network input, (1, 3,
    H, W) float32, by the official dataset's float32 operations."""
    img = rgb.astype(np.float32) / np.float32(255.0)
    img = (img - MEAN) / STD
    return torch.from_numpy(img.transpose(2, 0, 1).copy())[None]
