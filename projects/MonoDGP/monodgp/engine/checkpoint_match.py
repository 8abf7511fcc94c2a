# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Refuse a checkpoint that does not belong to the model being built.

mmengine loads ``load_from`` with ``strict=False``: a readable torch file of
another model only yields a "missing keys" warning and training starts from
the initial weights. :func:`check_checkpoint_matches` counts the tensors of
a checkpoint that fit the model (same name after the ``module.`` prefix is
stripped, same shape) and raises :class:`ForeignCheckpointError`, naming the
file and the counts, when too few do (``MonoDGPCheckpointMatchHook`` runs it on
every checkpoint a run loads).
"""
import logging
from collections.abc import Mapping
from typing import Any

import torch
from mmengine.logging import print_log

from ..errors import InputError

__all__ = ['ForeignCheckpointError', 'check_checkpoint_matches']


class ForeignCheckpointError(InputError, RuntimeError):
    """A readable checkpoint that is not one of this model."""


def _state_dict(checkpoint: Any, filename: str) -> Mapping:
    if not isinstance(checkpoint, Mapping):
        raise ForeignCheckpointError(
            f'{filename} holds a {type(checkpoint).__name__}, not a '
            'checkpoint dict (expected {"state_dict": ..., "meta": ...} or a '
            'bare state dict)')
    state = checkpoint.get('state_dict', checkpoint)
    if not isinstance(state, Mapping):
        raise ForeignCheckpointError(
            f'{filename}: "state_dict" is a {type(state).__name__}, not a '
            'dict of tensors')
    return {(k[len('module.'):] if k.startswith('module.') else k): v
            for k, v in state.items()}


def check_checkpoint_matches(model: torch.nn.Module,
                             checkpoint: Any,
                             filename: str = '<checkpoint>',
                             min_ratio: float = 0.5) -> int:
    """Count the checkpoint tensors that fit ``model``; raise if too few.

    Args:
        model (nn.Module): The model the checkpoint is loaded into.
        checkpoint (Any): What ``torch.load`` returned.
        filename (str): Named in the messages.
        min_ratio (float): Least fraction of the model's state dict entries
            that must be matched by name and shape. Defaults to 0.5.

    Returns:
        int: The number of matched entries.

    Raises:
        ForeignCheckpointError: If the file is not a checkpoint dict or
            fewer than ``min_ratio`` of the model entries (or none) match.
    """
    state = _state_dict(checkpoint, filename)
    target = model.state_dict()
    matched = [
        k for k, v in state.items() if k in target
        and isinstance(v, torch.Tensor) and v.shape == target[k].shape
    ]
    counts = (f'{len(matched)} of the model\'s {len(target)} state dict '
              f'entries matched by name and shape ({len(state)} entries in '
              'the file)')
    if not matched or len(matched) < min_ratio * len(target):
        extra = sorted(set(state) - set(target))[:5]
        raise ForeignCheckpointError(
            f'{filename} is not a checkpoint of this model '
            f'({type(model).__name__}): only {counts}; first unknown keys: '
            f'{extra}')
    if len(matched) < len(target):
        print_log(f'{filename}: {counts}; the others keep their initial '
                  'values.', logger='current', level=logging.WARNING)
    return len(matched)
