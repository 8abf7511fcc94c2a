# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Resume an epoch-based run in the middle of an epoch, same data order.

mmengine 0.10.7 restores ``epoch`` and ``iter`` from the checkpoint, but
``EpochBasedTrainLoop.run_epoch`` enumerates the dataloader from its first
batch: a run resumed from an ``iter_N.pth`` written mid-epoch trains the
already-seen batches of that epoch again (the epoch gets longer, the data
order shifts) and the global RNG restarts from the config seed.
``IterBasedTrainLoop`` does fast-forward its dataloader iterator, but the
RNG is not restored either.

:class:`MonoDGPMidEpochResumeHook` saves the RNG states (python, numpy, torch,
cuda; ``rng_state.py``; every rank's in a distributed run of
``MonoDGPRunner``) in every checkpoint and, after a mid-epoch resume, makes
the train sampler (``MonoDGPResumableSampler``, which can skip the first
samples of its next pass) skip the consumed samples and restores the RNG
right when the first resumed batch is drawn. With ``num_workers=0`` the
resumed run is then step-for-step the uninterrupted one; with workers the
data order is still exact, worker-side augmentation randomness is not.
Batch samplers that regroup indices (e.g. aspect-ratio grouping) are not
covered: skipping samples is only equal to skipping batches with the default
``BatchSampler``.
"""
import logging
from functools import partial
from typing import Optional

from mmdet3d.registry import HOOKS
from mmengine.hooks import Hook
from mmengine.logging import print_log
from mmengine.runner import EpochBasedTrainLoop

from ...datasets.samplers import MonoDGPResumableSampler
from ..rng_state import RNG_KEY, get_rng_state, rank_rng_state, set_rng_state

__all__ = ['MonoDGPMidEpochResumeHook']


@HOOKS.register_module()
class MonoDGPMidEpochResumeHook(Hook):
    """Continue a resumed run exactly where its checkpoint was written.

    Keep it in ``custom_hooks`` of every run that may be resumed (it also
    writes the RNG state into the checkpoints) and use
    ``sampler=dict(type='MonoDGPResumableSampler', shuffle=True)`` in the train
    dataloader of epoch-based runs.
    """

    priority = 'VERY_LOW'

    def __init__(self) -> None:
        self._rng_state: Optional[dict] = None
        self._restore_at_iter = False

    def before_save_checkpoint(self, runner, checkpoint: dict) -> None:
        """Store the RNG states in ``checkpoint['meta']`` (unless the
        runner put every rank's there)."""
        checkpoint.setdefault('meta', {}).setdefault(RNG_KEY,
                                                     get_rng_state())

    def after_load_checkpoint(self, runner, checkpoint: dict) -> None:
        """Keep this rank's RNG states of a checkpoint being resumed."""
        if runner._resume and isinstance(checkpoint, dict):
            stored = checkpoint.get('meta', {}).get(RNG_KEY)
            self._rng_state = None if stored is None else rank_rng_state(
                stored)

    def before_train(self, runner) -> None:
        """Skip the consumed part of the resumed epoch."""
        if runner.iter == 0:
            return
        if not isinstance(runner.train_loop, EpochBasedTrainLoop):
            # IterBasedTrainLoop fast-forwards its iterator itself
            self._restore_at_iter = self._rng_state is not None
            return
        self._skip_consumed(runner)

    def before_train_iter(self, runner, batch_idx: int,
                          data_batch=None) -> None:
        """Restore the RNG of an iteration-based resume."""
        if self._restore_at_iter:
            set_rng_state(self._rng_state)
            self._restore_at_iter = False

    def _skip_consumed(self, runner) -> None:
        loader = runner.train_dataloader
        done = runner.iter - runner.epoch * len(loader)
        if done <= 0:  # checkpoint of an epoch end: the RNG goes on here
            if self._rng_state is not None:
                set_rng_state(self._rng_state)
            return
        sampler = loader.sampler
        if not isinstance(sampler, MonoDGPResumableSampler):
            print_log(
                f'Resumed at iteration {runner.iter}, {done} batches into '
                f'epoch {runner.epoch + 1}, but the train sampler is '
                f'{type(sampler).__name__}: mmengine restarts the epoch '
                'from its first batch. Use MonoDGPResumableSampler to '
                'continue.',
                logger='current',
                level=logging.WARNING)
            return
        on_start = None if self._rng_state is None else partial(
            set_rng_state, self._rng_state)
        sampler.resume_from(done * loader.batch_size, on_start)
        print_log(f'Mid-epoch resume: skipping the {done} batches of epoch '
                  f'{runner.epoch + 1} trained before the checkpoint.',
                  logger='current', level=logging.INFO)
