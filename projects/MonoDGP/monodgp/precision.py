# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Precision of MonoDGP: float32 (default) or bfloat16 autocast.

``MonoDGP(inference_precision='bf16')`` (``--cfg-options
model.inference_precision=bf16``) runs the backbone, the input projection,
the region head, the visual encoder and the depth predictor under
``torch.autocast(dtype=torch.bfloat16)`` when the model is not training:
convolutions, linear layers and attention matmuls then run in bfloat16 (on
a CPU with AMX or AVX512-BF16, oneDNN's fast path), and the backbone input
is channels-last. The parts where rounding would move the result are kept
in float32 with :func:`float32`:

- deformable attention: the sampling locations (reference plus the
  projected offsets, which come from a bfloat16 linear layer), the
  softmax of the attention weights and the bilinear sampling itself;
- both decoders (2D and 3D: their 50 queries, the reference chain, their
  box refinements and their cross-attention on the memory, whose value
  projection then reads the bfloat16 memory in float32), and the initial
  reference projection;
- the depth-map softmax of the depth predictor;
- the whole prediction head: class, box, size, heading and depth branches
  and the geometry-error depth ``f * H / h + Z_err``; in training also the
  Hungarian matching and every loss.

Those parts run in float32 under any autocast, the ``optim_wrapper``'s of
mmengine (``--amp``: float16 with dynamic loss scaling; ``AmpOptimWrapper``
with ``dtype='bfloat16'``) as well: in float16 the focal loss of confident
logits overflows (mmcv's half kernel gives inf / NaN), the focal match
cost's ``eps`` of 1e-8 underflows to 0, and mmcv's focal kernel has no
bfloat16 at all.

Mixed-precision training is mmengine's ``AmpOptimWrapper`` (CUDA only).
"""
import contextlib
import functools
import warnings
from typing import Any, Callable, Optional

import torch
from mmengine.utils import digit_version
from torch import Tensor

__all__ = ['PRECISIONS', 'FP32', 'BF16', 'check_precision', 'autocast',
           'autocast_enabled', 'autocast_dtype', 'float32', 'to_float32',
           'cpu_has_native_bf16', 'EmulatedBF16Warning']

#: Default: every op in float32, what the official code computes.
FP32 = 'fp32'
#: bfloat16 autocast with float32 where precision matters (module doc).
BF16 = 'bf16'
PRECISIONS = (FP32, BF16)


def check_precision(precision: str) -> str:
    """Return ``precision`` if it is one of :data:`PRECISIONS`.

    Raises:
        ValueError: For any other value.
    """
    if precision not in PRECISIONS:
        raise ValueError(f'the precision must be one of {PRECISIONS}, '
                         f'got {precision!r}')
    return precision


class EmulatedBF16Warning(UserWarning):
    """bfloat16 asked for on a CPU that has no bfloat16 instructions."""


#: torch's CPU feature checks (torch 2.3+) and the Linux CPU flags that
#: mean the same where torch has no such check.
BF16_CPU_CHECKS = ('_is_avx512_bf16_supported', '_is_amx_tile_supported')
BF16_CPU_FLAGS = ('avx512_bf16', 'amx_bf16')
CPUINFO = '/proc/cpuinfo'


def cpu_has_native_bf16() -> bool:
    """Whether this CPU has bfloat16 instructions (AVX512-BF16 or AMX);
    without them oneDNN emulates bfloat16, slower than float32. oneDNN's
    own ``_is_mkldnn_bf16_supported`` says yes on any AVX-512 CPU, so
    torch's CPU feature checks decide, or the CPU flags of
    ``/proc/cpuinfo`` on a torch without them."""
    checks = [getattr(torch.cpu, name, None) for name in BF16_CPU_CHECKS]
    if all(check is not None for check in checks):
        return any(bool(check()) for check in checks)
    try:
        with open(CPUINFO) as f:
            flags = set(f.read().split())
    except OSError:
        return False
    return any(flag in flags for flag in BF16_CPU_FLAGS)


@functools.lru_cache(maxsize=None)
def _warn_emulated_bf16() -> None:
    """Once per process (a ``catch_warnings`` block elsewhere would make
    Python's own once-per-location filter repeat it every batch)."""
    warnings.warn(
        'bf16 on a CPU without AVX512-BF16 or AMX: oneDNN emulates '
        'bfloat16, which is slower than fp32 here (docs/deployment.md)',
        EmulatedBF16Warning)


def autocast(precision: str, device_type: str):
    """The autocast context of ``precision`` on ``device_type``.

    Args:
        precision (str): One of :data:`PRECISIONS`.
        device_type (str): ``'cpu'`` or ``'cuda'``.

    Returns:
        A context manager: ``torch.autocast`` to bfloat16 for ``'bf16'``, a
        no-op for ``'fp32'``.
    """
    if check_precision(precision) == FP32:
        return contextlib.nullcontext()
    if device_type == 'cpu' and not cpu_has_native_bf16():
        _warn_emulated_bf16()
    return torch.autocast(device_type=device_type, dtype=torch.bfloat16)


#: ``torch.is_autocast_enabled`` takes a device type from torch 2.4 on;
#: before, it answers for CUDA and ``is_autocast_cpu_enabled`` for the CPU.
_AUTOCAST_QUERY_TAKES_DEVICE = digit_version(
    torch.__version__) >= digit_version('2.4.0')


def autocast_enabled(device_type: str) -> bool:
    """Whether autocast is on for ``device_type`` (``'cpu'``, ``'cuda'``)."""
    if _AUTOCAST_QUERY_TAKES_DEVICE:
        return torch.is_autocast_enabled(device_type)
    if device_type == 'cpu':
        return torch.is_autocast_cpu_enabled()
    return torch.is_autocast_enabled()


def autocast_dtype(device_type: str) -> Optional[torch.dtype]:
    """The dtype autocast casts to on ``device_type``; None when it is
    off."""
    if not autocast_enabled(device_type):
        return None
    if _AUTOCAST_QUERY_TAKES_DEVICE:
        return torch.get_autocast_dtype(device_type)
    if device_type == 'cpu':
        return torch.get_autocast_cpu_dtype()
    return torch.get_autocast_gpu_dtype()


def to_float32(obj: Any) -> Any:
    """Floating tensors of a nested dict / list / tuple cast to float32."""
    if torch.is_tensor(obj):
        return obj.float() if obj.is_floating_point() else obj
    if isinstance(obj, dict):
        return {key: to_float32(value) for key, value in obj.items()}
    if isinstance(obj, (list, tuple)):
        return type(obj)(to_float32(value) for value in obj)
    return obj


def _device_type(obj: Any) -> Optional[str]:
    """Device type of the first tensor in ``obj`` (nested lists, tuples
    and dicts), or None."""
    if isinstance(obj, Tensor):
        return obj.device.type
    values = obj.values() if isinstance(obj, dict) else obj if isinstance(
        obj, (list, tuple)) else ()
    for value in values:
        found = _device_type(value)
        if found is not None:
            return found
    return None


def float32(fn: Callable, *args, **kwargs) -> Any:
    """``fn(*args, **kwargs)`` in float32, also inside an autocast region.

    Outside autocast this is exactly ``fn(*args, **kwargs)`` (the float32
    path is not touched). Inside, autocast is switched off for the call
    and the floating tensors among the arguments (also inside lists and
    dicts) are cast to float32, so ``fn`` and the modules it calls compute
    in float32 and return float32.

    Args:
        fn (callable): A function or module.
        *args, **kwargs: Its arguments.

    Returns:
        What ``fn`` returns.
    """
    device_type = _device_type((args, kwargs)) or 'cpu'
    if not autocast_enabled(device_type):
        return fn(*args, **kwargs)
    with torch.autocast(device_type=device_type, enabled=False):
        return fn(*to_float32(args), **to_float32(kwargs))
