# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Local checkpoint loading that works with torch >= 2.6.

torch 2.6 changed ``torch.load`` to ``weights_only=True`` by default. mmengine
0.10.7 calls ``torch.load(filename, map_location=...)``, and the checkpoints
its runner writes hold ``mmengine.logging.HistoryBuffer`` and numpy objects in
``message_hub``, so ``load_from`` and ``resume`` raise ``UnpicklingError``
(mmengine#1655). Importing this module (the plugin's ``__init__`` does, and
every config imports the plugin) re-registers mmengine's loader for local
paths with the pre-2.6 behaviour and with errors that name the file.

NOTE: ``weights_only=False`` runs the pickle, as every torch < 2.6 did: only
load checkpoints you trust.
"""
import os.path as osp
import pickle
import zipfile
from typing import Any, Optional

import torch
from mmengine.runner.checkpoint import CheckpointLoader

__all__ = ['CheckpointReadError', 'load_local_checkpoint']


class CheckpointReadError(RuntimeError):
    """A checkpoint file exists but cannot be read as a torch checkpoint."""


@CheckpointLoader.register_scheme(prefixes='', force=True)
def load_local_checkpoint(filename: str,
                          map_location: Optional[Any] = None) -> Any:
    """Load a checkpoint from a local path, as mmengine's default loader.

    Args:
        filename (str): Path of the checkpoint file.
        map_location (str | torch.device | callable, optional): Passed to
            :func:`torch.load`.

    Returns:
        dict | OrderedDict: The loaded checkpoint.

    Raises:
        FileNotFoundError: If ``filename`` is not a file.
        CheckpointReadError: If the file is truncated or is not a torch
            checkpoint.
    """
    filename = osp.expanduser(filename)
    if not osp.isfile(filename):
        raise FileNotFoundError(f'{filename} can not be found.')
    try:
        return torch.load(
            filename, map_location=map_location, weights_only=False)
    except (EOFError, OSError, RuntimeError, pickle.UnpicklingError,
            zipfile.BadZipFile, ValueError) as err:
        raise CheckpointReadError(
            f'Cannot read checkpoint {filename}: the file is truncated or '
            f'is not a PyTorch checkpoint ({type(err).__name__}: {err})'
        ) from err
