# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Which rotated BEV IoU mmdet3d's KITTI evaluation uses: its numba-CUDA
kernel where that kernel runs, else the CPU port of ``rotate_iou_cpu.py``.

mmdet3d 1.4.0's ``kitti_utils/eval.py`` imports ``rotate_iou_gpu_eval``
from ``kitti_utils/rotate_iou.py`` lazily, inside ``bev_box_overlap`` and
``d3_box_overlap``; that module compiles its CUDA kernels when imported.
``numba.cuda.is_available()`` only sees a driver: a GPU host without
NVVM / libdevice, or with a driver numba cannot use, fails at that import,
at the end of the first epoch. So the kernel is used only after a probe
call (:func:`cuda_rotate_iou_works`: import it, run it on a few boxes,
compare with the port) has succeeded; otherwise :func:`cpu_rotate_iou`
puts a small module with the CPU function under that name in
``sys.modules`` for the duration of a ``with`` block, and logs why once per
process.
"""
import contextlib
import functools
import importlib
import logging
import sys
import types
from importlib.machinery import ModuleSpec
from typing import Iterator, Optional, Tuple

import numpy as np
from mmengine.logging import print_log

from .rotate_iou_cpu import rotate_iou_cpu_eval

__all__ = ['ROTATE_IOU_MODULE', 'cpu_rotate_iou', 'cuda_rotate_iou_works',
           'compare_cuda_rotate_iou']

#: Full name of mmdet3d's CUDA module that the CPU port stands in for.
ROTATE_IOU_MODULE = 'mmdet3d.evaluation.functional.kitti_utils.rotate_iou'
#: The probe's boxes (x, y, x_size, y_size, yaw): two overlapping yawed
#: boxes, an axis-aligned one and one far from the others.
PROBE_BOXES = np.array(
    [[0., 0., 2., 4., 0.3], [1., 0.5, 2., 4., -0.2], [0.5, 0., 3., 1., 0.],
     [10., 10., 1., 1., 1.2]], dtype=np.float32)
#: Largest IoU difference the probe accepts: a GPU computes cos / sin in
#: float32 and fuses multiply-adds, the port follows numba's simulator
#: (``rotate_iou_cpu.py``), so they differ in the last float32 bits.
PROBE_TOLERANCE = 1e-4
#: Marks the stand-in module.
_STUB_FLAG = '__monodgp_cpu_rotate_iou__'
#: What the stand-in replaced when there was no such module.
_ABSENT = object()


def compare_cuda_rotate_iou(
        boxes: np.ndarray = PROBE_BOXES,
        query_boxes: Optional[np.ndarray] = None
) -> Tuple[Optional[float], str]:
    """Run mmdet3d's CUDA IoU on ``boxes`` and compare it with the port.

    Args:
        boxes (np.ndarray): (N, 5) boxes.
        query_boxes (np.ndarray, optional): (K, 5); ``boxes`` if None.

    Returns:
        tuple: (largest absolute IoU difference, or None where the kernel
        cannot run; a one-line reason when it cannot).
    """
    query_boxes = boxes if query_boxes is None else query_boxes
    try:
        from numba import cuda
        available = bool(cuda.is_available())
    except Exception as err:  # noqa: BLE001 - numba without CUDA support
        return None, f'numba has no CUDA support ({type(err).__name__})'
    if not available:
        return None, 'numba sees no CUDA GPU'
    if _installed():
        return None, 'the CPU port is in place of the kernel'
    try:
        module = importlib.import_module(ROTATE_IOU_MODULE)  # compiles
        got = np.asarray(module.rotate_iou_gpu_eval(boxes, query_boxes, -1))
    except Exception as err:  # noqa: BLE001 - any failure: not usable
        first = (str(err).strip().splitlines() or [''])[0]
        return None, f'the kernel failed: {type(err).__name__}: {first}'
    want = rotate_iou_cpu_eval(boxes, query_boxes, -1)
    if got.shape != want.shape:
        return None, f'the kernel gave shape {got.shape}, not {want.shape}'
    return float(np.abs(got.astype(np.float64) - want).max()), ''


@functools.lru_cache(maxsize=None)
def cuda_rotate_iou_works() -> bool:
    """Whether mmdet3d's CUDA IoU runs here and agrees with the port on
    :data:`PROBE_BOXES` (checked once per process; logs one line when it
    does not)."""
    diff, reason = compare_cuda_rotate_iou()
    if diff is not None and diff > PROBE_TOLERANCE:
        reason = f'the kernel is {diff:.3g} off the CPU port'
    works = diff is not None and not reason
    if not works:
        print_log(
            f'KITTI BEV/3D IoU: the CPU port ({reason})', logger='current',
            level=logging.WARNING
            if 'kernel' in reason else logging.INFO)
    return works


def _installed() -> bool:
    return bool(getattr(sys.modules.get(ROTATE_IOU_MODULE), _STUB_FLAG,
                        False))


def _install() -> None:
    """Put the CPU stand-in under :data:`ROTATE_IOU_MODULE`, keeping what
    was there for :func:`_uninstall`."""
    stub = types.ModuleType(
        ROTATE_IOU_MODULE, 'CPU stand-in for mmdet3d rotate_iou (MonoDGP '
        'projects.MonoDGP.monodgp.evaluation.rotate_iou_selection).')
    stub.__spec__ = ModuleSpec(ROTATE_IOU_MODULE, None)
    stub.__package__ = ROTATE_IOU_MODULE.rpartition('.')[0]
    stub.rotate_iou_gpu_eval = rotate_iou_cpu_eval
    setattr(stub, _STUB_FLAG, True)
    stub.replaced = sys.modules.get(ROTATE_IOU_MODULE, _ABSENT)
    sys.modules[ROTATE_IOU_MODULE] = stub
    parent = sys.modules.get(stub.__package__)
    if parent is not None:
        setattr(parent, 'rotate_iou', stub)


def _uninstall() -> None:
    """Put back what :func:`_install` replaced (or nothing)."""
    stub = sys.modules[ROTATE_IOU_MODULE]
    parent = sys.modules.get(stub.__package__)
    if stub.replaced is _ABSENT:
        del sys.modules[ROTATE_IOU_MODULE]
        if parent is not None and getattr(parent, 'rotate_iou',
                                          None) is stub:
            delattr(parent, 'rotate_iou')
    else:
        sys.modules[ROTATE_IOU_MODULE] = stub.replaced
        if parent is not None and stub.replaced is not None:
            setattr(parent, 'rotate_iou', stub.replaced)


@contextlib.contextmanager
def cpu_rotate_iou(force: bool = False) -> Iterator[bool]:
    """mmdet3d's KITTI evaluation with the CPU IoU where the CUDA one does
    not run, in a block; ``sys.modules`` is as before after it.

    Args:
        force (bool): The CPU port even where the kernel runs (the same
            numbers on every machine). Defaults to False.

    Yields:
        bool: True when the CPU port is in effect inside the block.
    """
    if _installed():  # an outer block put it in
        yield True
        return
    if not force and cuda_rotate_iou_works():
        yield False
        return
    _install()
    try:
        yield True
    finally:
        _uninstall()
