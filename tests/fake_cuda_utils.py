# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Device-placement check without a GPU: CPU tensors that act as CUDA ones.

torch's ``FakeTensorMode`` cannot run this model on a CPU-only build (its
fake CUDA tensors abort in indexing assignments, ``F.interpolate`` and
autograd with "not linked with support for cuda devices"), so this check
tags real CPU tensors instead. :class:`FakeCudaMode` (a
``TorchFunctionMode``) gives every tensor a device tag, answers ``.device``,
``.is_cuda`` and ``.get_device()`` from it, turns ``device='cuda'`` into a
CPU allocation tagged ``cuda``, and raises :class:`DeviceMismatchError`
where CUDA would raise: an operator mixing CUDA and CPU tensors (other than
0-dim CPU tensors and ``copy_``), a CPU tensor indexed with CUDA indices,
or ``.numpy()`` of a CUDA tensor. What it cannot see: code branching on
``torch.cuda`` availability takes its CPU branch (mmcv's deformable
attention kernel, autocast), operators run inside autograd's engine are
not traced (their devices follow the forward's), and tensors made where
the mode cannot see (autograd's gradients) carry no tag and match any
device. Values assigned with ``[]`` may come from either device (a copy).
"""
import os.path as osp
import traceback

import pytest
import torch
from torch.overrides import TorchFunctionMode

TAG = '_fake_device'
CUDA = torch.device('cuda', 0)
_HERE = osp.abspath(__file__)
_TORCH = osp.dirname(torch.__file__)


def modes_see_indexing() -> bool:
    """Whether this torch calls a ``TorchFunctionMode`` for tensor
    indexing (torch 2.1 does not, so the mode cannot tag what indexing
    returns)."""
    seen = []

    class Probe(TorchFunctionMode):

        def __torch_function__(self, func, types, args=(), kwargs=None):
            seen.append(func)
            return func(*args, **(kwargs or {}))

    with Probe():
        torch.zeros(2)[0]
    return len(seen) > 1


#: Skip marker of the tests that need :func:`modes_see_indexing`.
needs_indexing_modes = pytest.mark.skipif(
    not modes_see_indexing(),
    reason='this torch calls no torch-function mode for tensor indexing '
    '(torch 2.1): the fake CUDA tags would be lost there')


class DeviceMismatchError(RuntimeError):
    """A CPU tensor met a CUDA tensor where CUDA would raise."""


def tag(tensor: torch.Tensor, device: str) -> torch.Tensor:
    """Mark ``tensor`` as living on ``device`` ('cuda' or 'cpu')."""
    setattr(tensor, TAG, device)
    return tensor


def device_of(tensor: torch.Tensor):
    """'cuda', 'cpu' or None (made where the mode could not see)."""
    return getattr(tensor, TAG, None)


def to_fake_cuda(module: torch.nn.Module) -> torch.nn.Module:
    """Tag a module's parameters and buffers as CUDA ones."""
    for tensor in list(module.parameters()) + list(module.buffers()):
        tag(tensor, 'cuda')
    return module


def _device_type(device):
    if device is None:
        return None
    if isinstance(device, int):
        return 'cuda'
    return torch.device(device).type


def _is_device(arg) -> bool:
    if isinstance(arg, torch.device):
        return True
    if isinstance(arg, str):
        try:
            torch.device(arg)
        except RuntimeError:
            return False
        return True
    return False


def _tensors(obj, depth=0):
    if isinstance(obj, torch.Tensor):
        yield obj
    elif depth < 2 and isinstance(obj, (list, tuple)):
        for item in obj:
            yield from _tensors(item, depth + 1)
    elif depth < 2 and isinstance(obj, dict):
        for item in obj.values():
            yield from _tensors(item, depth + 1)


def _caller() -> str:
    """The innermost frame outside torch and this file."""
    for frame in reversed(traceback.extract_stack()[:-2]):
        path = osp.abspath(frame.filename)
        if path != _HERE and not path.startswith(_TORCH):
            return f'{frame.filename}:{frame.lineno} ({frame.name})'
    return '?'


def _name(func) -> str:
    owner = getattr(func, '__self__', None)
    name = getattr(func, '__name__', repr(func))
    if name == '__get__' and owner is not None:
        return getattr(owner, '__name__', repr(owner))
    return name


#: properties answered from the tag
_DEVICE_PROPERTIES = {'device', 'is_cuda', 'is_cpu'}
#: operators that wait for a CUDA tensor's values on the host: copies to
#: the host, Python numbers of tensors, and outputs whose size depends on
#: the values (indexing with a boolean mask too, see ``_syncs``)
_HOST_SYNCS = {'item', 'tolist', '__bool__', '__float__', '__int__',
               '__index__', 'nonzero', 'argwhere', 'masked_select', 'unique',
               'unique_consecutive', 'repeat_interleave'}
#: operators whose tensor arguments may sit on different devices
_CROSS_DEVICE = {'copy_', 'to', 'cuda', 'cpu', 'type_as', 'new_tensor'}
#: indexing: the index tensors may stay on the CPU
_INDEXING = {'__getitem__', '__setitem__'}


class FakeCudaMode(TorchFunctionMode):
    """Trace devices as if tagged tensors lived on ``cuda:0``.

    Attributes:
        checked (int): Operators whose devices were compared.
        cuda_outputs (int): Outputs tagged 'cuda'.
        cpu_islands (list[str]): Where CUDA tensors went to the CPU
            (``.cpu()`` / ``.to('cpu')``), with the caller.
        host_syncs (list[str]): ``'op at caller'`` of every operator that
            would make the host wait for a CUDA tensor (the islands, Python
            numbers of CUDA tensors, value-sized outputs).
    """

    def __init__(self):
        super().__init__()
        self.checked = 0
        self.cuda_outputs = 0
        self.cpu_islands = []
        self.host_syncs = []

    def __torch_function__(self, func, types, args=(), kwargs=None):
        kwargs = dict(kwargs or {})
        name = _name(func)
        if name in _DEVICE_PROPERTIES and getattr(func, '__name__',
                                                  '') == '__get__':
            fake = device_of(args[0]) == 'cuda'
            if name == 'device':
                return CUDA if fake else func(*args, **kwargs)
            return fake if name == 'is_cuda' else not fake
        if name == 'get_device':
            return 0 if device_of(args[0]) == 'cuda' else func(*args)
        if name in ('numpy', '__array__') and device_of(args[0]) == 'cuda':
            raise DeviceMismatchError(
                f'.{name}() of a CUDA tensor at {_caller()}')
        self._count_sync(name, args)
        target, args, kwargs = self._target(name, args, kwargs)
        inputs = list(_tensors(args)) + list(_tensors(kwargs))
        if name not in _CROSS_DEVICE:
            self._check(name, args, inputs)
        # there is no CUDA to move to: the tensor stays, its tag changes
        out = args[0] if name == 'cuda' else func(*args, **kwargs)
        if target is None:
            known = {device_of(t) for t in inputs} - {None}
            target = ('cuda' if 'cuda' in known else
                      'cpu' if known or not inputs else None)
        if target is None:
            return out
        return self._tag_outputs(out, inputs, target)

    def _count_sync(self, name, args):
        first = args[0] if args else None
        if not isinstance(first, torch.Tensor) or device_of(first) != 'cuda':
            return
        if name in _HOST_SYNCS or name in _INDEXING and any(
                t.dtype == torch.bool for t in _tensors(args[1])):
            self.host_syncs.append(f'{name} at {_caller()}')

    def _target(self, name, args, kwargs):
        """The device an explicit argument asks for; CUDA becomes CPU."""
        target = None
        if 'device' in kwargs and kwargs['device'] is not None:
            target = _device_type(kwargs['device'])
            kwargs['device'] = 'cpu'
        if name == 'to':
            rest = []
            for arg in args[1:]:
                if _is_device(arg) or isinstance(arg, int) and \
                        not isinstance(arg, bool):
                    target = _device_type(arg)
                    arg = 'cpu'
                elif isinstance(arg, torch.Tensor):
                    target = device_of(arg) or target
                rest.append(arg)
            args = (args[0], *rest)
        elif name == 'cuda':
            target = 'cuda'
            args, kwargs = args[:1], {}
        elif name == 'cpu':
            target = 'cpu'
        elif name == 'type_as':
            target = device_of(args[1])
        if target == 'cpu' and name in ('cpu', 'to') and \
                device_of(args[0]) == 'cuda':
            self.cpu_islands.append(_caller())
            self.host_syncs.append(f'{name} at {_caller()}')
        return target, args, kwargs

    def _check(self, name, args, inputs):
        self.checked += 1
        if name in _INDEXING:
            # indices may be on the CPU or on the indexed tensor's device;
            # an assigned value is copied across devices
            if device_of(args[0]) == 'cpu' and any(
                    device_of(t) == 'cuda' for t in _tensors(args[1])):
                raise DeviceMismatchError(
                    f'{name}: a CPU tensor indexed by CUDA indices at '
                    f'{_caller()}')
            return
        devices = {device_of(t) for t in inputs
                   if not (t.dim() == 0 and device_of(t) != 'cuda')}
        devices.discard(None)
        if len(devices) > 1:
            raise DeviceMismatchError(
                f'{name}: CUDA and CPU tensors at {_caller()}')

    def _tag_outputs(self, out, inputs, target):
        def visit(obj):
            if isinstance(obj, torch.Tensor):
                is_input = any(obj is t for t in inputs)
                if is_input and device_of(obj) not in (None, target):
                    obj, is_input = obj.clone(), False  # a transfer copies
                if not is_input or device_of(obj) is None:
                    tag(obj, target)
                    self.cuda_outputs += target == 'cuda'
                return obj
            if isinstance(obj, tuple) and hasattr(obj, '_fields'):
                return type(obj)(*(visit(o) for o in obj))
            if isinstance(obj, (list, tuple)):
                return type(obj)(visit(o) for o in obj)
            return obj

        return visit(out)
