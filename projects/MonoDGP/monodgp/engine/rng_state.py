# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""The random state a resumed run continues with: python's, numpy's,
torch's and CUDA's generators, as checkpoints store them
(``meta['rng_state']``: one state, or a list by rank of a distributed
run)."""
import logging
import random
from typing import Union

import numpy as np
import torch
from mmengine.dist import get_rank, get_world_size
from mmengine.logging import print_log

from .checkpoint_loader import from_weights_only

__all__ = ['RNG_KEY', 'get_rng_state', 'set_rng_state', 'rank_rng_state']

#: The key of ``checkpoint['meta']``.
RNG_KEY = 'rng_state'


def get_rng_state() -> dict:
    """The python, numpy, torch and (if any) cuda RNG states."""
    state = dict(
        python=random.getstate(),
        numpy=np.random.get_state(),
        torch=torch.get_rng_state())
    if torch.cuda.is_available() and torch.cuda.is_initialized():
        state['cuda'] = torch.cuda.get_rng_state_all()
    return state


def set_rng_state(state: dict) -> None:
    """Restore what :func:`get_rng_state` returned (also in the
    weights-only form of a checkpoint)."""
    state = from_weights_only(state)
    random.setstate(state['python'])
    np.random.set_state(state['numpy'])
    torch.set_rng_state(state['torch'])
    if 'cuda' in state and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(state['cuda'])


def rank_rng_state(stored: Union[dict, list]) -> dict:
    """This rank's state of a checkpoint's ``meta['rng_state']``.

    A list (a distributed run's, by rank) gives this rank's entry; one
    written by another number of processes cannot be continued exactly,
    so this rank takes entry ``rank % len`` and says so.
    """
    if isinstance(stored, dict):
        return stored
    rank, world_size = get_rank(), get_world_size()
    if len(stored) != world_size:
        print_log(
            f'The checkpoint holds the RNG states of {len(stored)} processes '
            f'and this run has {world_size}: rank {rank} continues with '
            f'those of rank {rank % len(stored)} (not an exact resume).',
            logger='current', level=logging.WARNING)
    return stored[rank % len(stored)]
