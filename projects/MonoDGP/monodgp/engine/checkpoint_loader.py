# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Checkpoint files that cannot run code: weights-only loading and saving.

``torch.load(weights_only=True)`` rebuilds only tensors, containers and the
globals of an allow-list, so a crafted pickle cannot run code. torch takes
extra globals for that list from 2.5 on (``torch.serialization.
safe_globals``); on older torch (2.1 to 2.4) the file is read by
:class:`RestrictedUnpickler`, a pickle ``Unpickler`` whose ``find_class``
returns only torch's own weights-only globals and the allow-list below, and
refuses the rest in the same words. Two kinds of files hold more than
tensors:

- checkpoints of mmengine 0.10's runner (and of this plugin before it wrote
  weights-only files) keep ``mmengine.logging.HistoryBuffer`` objects and
  numpy arrays and scalars in ``message_hub`` and ``meta``;
- official MonoDGP checkpoints keep a numpy scalar (``best_result``).

:func:`load_checkpoint_file` allow-lists exactly those types
(:data:`CHECKPOINT_GLOBALS`) for the one call, and raises
:class:`UnsafeCheckpointError` naming the file and the type for anything
else. :func:`to_weights_only` turns those objects into tensors and tagged
dicts before a checkpoint is saved (``MonoDGPRunner``), so that the files
this plugin writes load with plain ``torch.load`` under torch >= 2.6
(mmengine's and mmdet3d's own loaders), and :func:`from_weights_only` turns
them back when a run resumes. Nothing here changes how other code loads
checkpoints.
"""
import _compat_pickle
import codecs
import collections
import copy
import os.path as osp
import pickle
import re
import types
import warnings
import zipfile
from typing import Any, Callable, Dict, List, Optional, Union

import numpy as np
import torch
from mmengine.logging import HistoryBuffer

from ..errors import InputError

__all__ = [
    'CheckpointReadError', 'UnsafeCheckpointError', 'CHECKPOINT_GLOBALS',
    'TRUST_HINT', 'RestrictedUnpickler', 'TORCH_HAS_SAFE_GLOBALS',
    'load_checkpoint_file', 'to_weights_only', 'from_weights_only'
]

#: How to load a trusted file that needs other types; every tool that reads
#: a checkpoint has this flag (configs: ``trust_checkpoint = True``).
TRUST_HINT = ('if you trust this file, load it anyway with '
              '--trust-checkpoint (it then runs the pickle)')
#: Tag of a ``HistoryBuffer`` stored as plain data.
HISTORY_BUFFER_TAG = '__history_buffer__'
#: Tag of a numpy array stored as a tensor.
NDARRAY_TAG = '__ndarray__'
#: The numpy dtype of an unsigned array stored as the signed tensor of the
#: same width (torch before 2.3 has no uint16 / 32 / 64 tensors; numpy's
#: random state is uint32).
NDARRAY_DTYPE = '__dtype__'
UNSIGNED_VIEWS = {'u2': np.int16, 'u4': np.int32, 'u8': np.int64}
#: The statistics ``HistoryBuffer`` pickles by reference (``getattr`` of
#: the class): its default statistics methods.
HISTORY_BUFFER_METHODS = ('min', 'max', 'current', 'mean')


class CheckpointReadError(InputError, RuntimeError):
    """A checkpoint file exists but cannot be read as a torch checkpoint."""


class UnsafeCheckpointError(CheckpointReadError):
    """A checkpoint needs a pickled type outside the allow-list.

    Attributes:
        filename (str): The file.
        global_name (str): The first refused type, e.g. ``builtins.open``.
    """

    def __init__(self, filename: str, global_name: str) -> None:
        self.filename, self.global_name = filename, global_name
        super().__init__(
            f'Refused to load checkpoint {filename}: it needs the pickled '
            f'type {global_name}, which a weights-only load does not '
            f'rebuild (it could run code); {TRUST_HINT}')


def _history_buffer_method(owner: Any, name: str) -> Callable:
    """``getattr`` restricted to what ``HistoryBuffer`` pickles: its
    default statistics methods, looked up on the class."""
    if owner is HistoryBuffer and name in HISTORY_BUFFER_METHODS:
        return getattr(HistoryBuffer, name)
    raise pickle.UnpicklingError(
        'Unsupported global: GLOBAL builtins.getattr (only the statistics '
        f'of HistoryBuffer are allowed, not {name!r} of {owner!r})')


def _numpy_globals() -> List[Any]:
    """The numpy globals of pickled numeric arrays and scalars (not object
    arrays), under the module names numpy 1.x (``numpy.core``) and 2.x
    (``numpy._core``) write, and the dtype classes they rebuild."""
    multiarray = np.core.multiarray
    out = [(np.ndarray, 'numpy.ndarray'), (np.dtype, 'numpy.dtype')]
    for module in ('numpy.core.multiarray', 'numpy._core.multiarray'):
        out += [(multiarray._reconstruct, f'{module}._reconstruct'),
                (multiarray.scalar, f'{module}.scalar')]
    dtype_classes = {
        type(np.dtype(code))
        for code in np.typecodes['All'] if code not in 'OVMm'
    }
    return out + sorted(dtype_classes - {np.dtype}, key=str)


#: Everything a weights-only load of mmengine's, this plugin's and the
#: official checkpoints needs besides torch's own allow-list.
CHECKPOINT_GLOBALS = [
    (HistoryBuffer, 'mmengine.logging.history_buffer.HistoryBuffer'),
    (_history_buffer_method, 'builtins.getattr'),
] + _numpy_globals()

#: Whether this torch takes extra weights-only globals for one call.
TORCH_HAS_SAFE_GLOBALS = hasattr(torch.serialization, 'safe_globals')


def _restricted_globals() -> Dict[str, Any]:
    """``module.name`` -> object of everything :class:`RestrictedUnpickler`
    rebuilds: torch's weights-only globals, plus what later versions of
    that list hold and torch 2.1's lacks (every dtype, ``torch.device``,
    ``_codecs.encode`` for the bytes of pickle protocol 2,
    ``collections.Counter`` of a scheduler's milestones), and
    :data:`CHECKPOINT_GLOBALS`."""
    from torch import _weights_only_unpickler
    allowed = dict(_weights_only_unpickler._get_allowed_globals())
    for value in vars(torch).values():
        if isinstance(value, torch.dtype):
            allowed[str(value)] = value
    allowed['torch.device'] = torch.device
    allowed['_codecs.encode'] = codecs.encode
    allowed['collections.Counter'] = collections.Counter
    for entry in CHECKPOINT_GLOBALS:
        obj, name = entry if isinstance(entry, tuple) else (
            entry, f'{entry.__module__}.{entry.__qualname__}')
        allowed[name] = obj
    return allowed


class RestrictedUnpickler(pickle.Unpickler):
    """A pickle ``Unpickler`` that builds only allow-listed globals.

    Every global of a pickle (``GLOBAL``, ``STACK_GLOBAL``, ``INST``,
    ``OBJ``, the copyreg extensions) is looked up through ``find_class``,
    so code can only be called through what :func:`_restricted_globals`
    lists; anything else raises ``pickle.UnpicklingError`` with torch's
    wording (``Unsupported global: GLOBAL module.name``).
    """

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self._allowed = _restricted_globals()

    def find_class(self, module: str, name: str) -> Any:
        # pickle protocol 2 (torch 2.1's default) names Python 2 modules
        # (``__builtin__``); pickle's own find_class maps them so
        module, name = _compat_pickle.NAME_MAPPING.get(
            (module, name),
            (_compat_pickle.IMPORT_MAPPING.get(module, module), name))
        key = f'{module}.{name}'
        if key not in self._allowed:
            raise pickle.UnpicklingError(
                f'Unsupported global: GLOBAL {key} was not an allowed global '
                'by default')
        return self._allowed[key]


#: The ``pickle_module`` that :func:`torch.load` reads with
#: :class:`RestrictedUnpickler` (the legacy format calls ``load``).
RESTRICTED_PICKLE = types.SimpleNamespace(
    Unpickler=RestrictedUnpickler,
    load=lambda file, **kwargs: RestrictedUnpickler(file, **kwargs).load(),
    __name__='monodgp_restricted_pickle')


def _load_weights_only(filename: str, map_location,
                       restricted: bool) -> Any:
    """``torch.load`` with the allow-list: torch's weights-only unpickler
    and ``safe_globals``, or :class:`RestrictedUnpickler` (``restricted``,
    the only way on torch without ``safe_globals``)."""
    if restricted:
        return torch.load(filename, map_location=map_location,
                          pickle_module=RESTRICTED_PICKLE, weights_only=False)
    with torch.serialization.safe_globals(CHECKPOINT_GLOBALS):
        return torch.load(
            filename, map_location=map_location, weights_only=True)


#: What torch names when a weights-only load meets a type it may not build.
_REFUSED_TYPE = re.compile(r'Unsupported global: GLOBAL ([\w.]+)|'
                           r"but got <class '([\w.]+)'>")
#: The line of torch's weights-only message that says what failed.
_WEIGHTS_ONLY_REASON = re.compile(r'WeightsUnpickler error: *\n*(.+)')
_READ_ERRORS = (EOFError, OSError, RuntimeError, pickle.UnpicklingError,
                zipfile.BadZipFile, ValueError, AttributeError, TypeError)


def load_checkpoint_file(filename: str,
                         map_location: Optional[Union[str, Callable,
                                                      torch.device]] = None,
                         trusted: bool = False,
                         restricted: bool = not TORCH_HAS_SAFE_GLOBALS
                         ) -> Any:
    """Read a local checkpoint without running pickled code.

    Args:
        filename (str): Path of the checkpoint file.
        map_location (str | torch.device | callable, optional): Passed to
            :func:`torch.load`.
        trusted (bool): Read the file with the full pickle
            (``weights_only=False``), which runs whatever the file holds.
            Only for files you trust. Defaults to False.
        restricted (bool): Read with :class:`RestrictedUnpickler` instead
            of torch's weights-only unpickler. Defaults to True only where
            torch has no ``safe_globals`` (before 2.5).

    Returns:
        Any: The loaded object (a dict for every checkpoint).

    Raises:
        FileNotFoundError: If ``filename`` is not a file.
        UnsafeCheckpointError: If the file needs a type outside
            :data:`CHECKPOINT_GLOBALS`.
        CheckpointReadError: If the file is truncated or is not a torch
            checkpoint.
    """
    filename = osp.expanduser(str(filename))
    if not osp.isfile(filename):
        raise FileNotFoundError(f'Checkpoint {filename} does not exist')
    try:
        if trusted:
            warnings.warn(f'Loading {filename} with the full pickle '
                          '(--trust-checkpoint): it can run code.')
            return torch.load(
                filename, map_location=map_location, weights_only=False)
        return _load_weights_only(filename, map_location, restricted)
    except _READ_ERRORS as err:
        message = str(err)
        refused = _REFUSED_TYPE.search(message)
        if refused and not trusted:
            raise UnsafeCheckpointError(
                filename, refused.group(1) or refused.group(2)) from err
        detail = _WEIGHTS_ONLY_REASON.search(message)
        reason = (detail.group(1) if detail else message).strip()
        reason = reason.splitlines()[0] if reason else ''
        raise CheckpointReadError(
            f'Cannot read checkpoint {filename}: the file is truncated or '
            f'is not a PyTorch checkpoint ({type(err).__name__}: {reason})'
        ) from err


def to_weights_only(obj: Any) -> Any:
    """A copy of ``obj`` that ``torch.load(weights_only=True)`` rebuilds.

    ``HistoryBuffer`` becomes a dict tagged :data:`HISTORY_BUFFER_TAG`
    (its histories as tensors), a numpy array a dict tagged
    :data:`NDARRAY_TAG` (a tensor of the same dtype; unsigned arrays of 16
    bits and more as the signed tensor of their bits, with their
    :data:`NDARRAY_DTYPE`), a numpy scalar a
    python number; dicts (keeping their type: ``OrderedDict``, the
    ``Counter`` of a scheduler's milestones), lists and tuples are walked,
    everything else is kept as it is.

    Args:
        obj (Any): A checkpoint or part of it.

    Returns:
        Any: The converted copy; :func:`from_weights_only` inverts it.
    """
    if isinstance(obj, HistoryBuffer):
        return {
            HISTORY_BUFFER_TAG: True,
            'log_history': torch.from_numpy(obj._log_history.copy()),
            'count_history': torch.from_numpy(obj._count_history.copy()),
            'max_length': int(obj.max_length)
        }
    if isinstance(obj, np.ndarray):
        array = np.ascontiguousarray(obj)
        if array.dtype.str[1:] in UNSIGNED_VIEWS:
            return {
                NDARRAY_TAG: torch.from_numpy(
                    array.view(UNSIGNED_VIEWS[array.dtype.str[1:]])),
                NDARRAY_DTYPE: array.dtype.str
            }
        return {NDARRAY_TAG: torch.from_numpy(array)}
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, dict):
        return _map_dict(obj, to_weights_only)
    if isinstance(obj, (list, tuple)) and not hasattr(obj, '_fields'):
        return type(obj)(to_weights_only(v) for v in obj)
    return obj


def _map_dict(obj: dict, func: Callable) -> dict:
    """A copy of ``obj`` (same type: ``OrderedDict``, ``Counter``, ...)
    with ``func`` applied to every value."""
    out = copy.copy(obj)
    for key, value in obj.items():
        out[key] = func(value)
    return out


def from_weights_only(obj: Any) -> Any:
    """Invert :func:`to_weights_only` (untagged data is returned as is).

    Args:
        obj (Any): A loaded checkpoint or part of it.

    Returns:
        Any: With ``HistoryBuffer`` objects and numpy arrays restored.
    """
    if isinstance(obj, dict):
        if obj.get(HISTORY_BUFFER_TAG) is True:
            return HistoryBuffer(obj['log_history'].numpy(),
                                 obj['count_history'].numpy(),
                                 obj['max_length'])
        if set(obj) == {NDARRAY_TAG}:
            return obj[NDARRAY_TAG].numpy()
        if set(obj) == {NDARRAY_TAG, NDARRAY_DTYPE}:
            return obj[NDARRAY_TAG].numpy().view(obj[NDARRAY_DTYPE])
        return _map_dict(obj, from_weights_only)
    if isinstance(obj, (list, tuple)) and not hasattr(obj, '_fields'):
        return type(obj)(from_weights_only(v) for v in obj)
    return obj
