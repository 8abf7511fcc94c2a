# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Write one resumable checkpoint when training is interrupted: Ctrl-C
(SIGINT) or the SIGTERM a cluster scheduler sends before it pre-empts a
job.

mmengine's runner calls no hook when ``KeyboardInterrupt`` escapes
``train_step``, and a SIGTERM ends the process without a word, so the last
checkpoint is whatever ``CheckpointHook`` wrote last.
:class:`MonoDGPInterruptCheckpointHook` installs handlers of both signals
for the duration of ``runner.train()``: the first signal only sets a flag,
the running iteration finishes, and the hook (run last in
``after_train_iter``, after the parameter schedulers stepped) saves
``interrupted_iter_{N}.pth``, points ``work_dir/last_checkpoint`` at it (so
``tools/train.py --resume`` picks it) and raises ``KeyboardInterrupt``. A
second signal interrupts at once, as without the hook.

In a distributed run every rank must stop after the same iteration (a rank
that stops one iteration early leaves the others waiting in a collective
for ever), whichever ranks got the signal: each rank's flag is all-reduced
(max) at the end of every iteration, one number, and all of them save and
stop together (rank 0 writes the file).

A terminal's Ctrl-C, and a scheduler's SIGTERM to the job's processes, also
reach the dataloader workers, which would exit on it, and the main process
would then fail ("DataLoader worker exited unexpectedly", or torch's
SIGCHLD handler) instead of saving: the hook makes the workers of the train
dataloader ignore both signals (wrapping its ``worker_init_fn``; the main
process still stops them). ``IterBasedTrainLoop`` starts its workers before
``before_train``, so there this applies from its second pass.
"""
import os.path as osp
import signal
import threading
from functools import partial
from typing import Callable, Optional

import torch
from mmdet3d.registry import HOOKS
from mmengine.dist import all_reduce, get_world_size, is_main_process
from mmengine.hooks import Hook
from mmengine.logging import print_log

__all__ = ['MonoDGPInterruptCheckpointHook', 'worker_init_ignoring_signals',
           'INTERRUPT_SIGNALS']

#: The signals that make the hook save and stop.
INTERRUPT_SIGNALS = (signal.SIGINT, signal.SIGTERM)


def worker_init_ignoring_signals(worker_id: int,
                                 init_fn: Optional[Callable] = None) -> None:
    """Make a dataloader worker ignore :data:`INTERRUPT_SIGNALS`, then run
    ``init_fn``.

    Args:
        worker_id (int): Worker id, passed on to ``init_fn``.
        init_fn (callable, optional): The loader's own ``worker_init_fn``.
    """
    for signum in INTERRUPT_SIGNALS:
        signal.signal(signum, signal.SIG_IGN)
    if init_fn is not None:
        init_fn(worker_id)


@HOOKS.register_module()
class MonoDGPInterruptCheckpointHook(Hook):
    """Save a checkpoint at the end of the iteration an interrupt arrived
    in, on every rank the same one.

    Args:
        filename_tmpl (str): Checkpoint name, formatted with the number of
            iterations done. Defaults to ``'interrupted_iter_{}.pth'``.
    """

    priority = 'LOWEST'

    def __init__(self, filename_tmpl: str = 'interrupted_iter_{}.pth'):
        self.filename_tmpl = filename_tmpl
        self.interrupted: Optional[str] = None
        self._previous = {}

    def before_train(self, runner) -> None:
        """Install the handlers (main thread only)."""
        self.interrupted = None
        if threading.current_thread() is not threading.main_thread():
            return
        self._previous = {
            signum: signal.signal(signum, self._on_signal)
            for signum in INTERRUPT_SIGNALS
        }
        loader = runner.train_dataloader
        if getattr(loader, 'num_workers', 0) > 0:
            loader.worker_init_fn = partial(
                worker_init_ignoring_signals, init_fn=loader.worker_init_fn)

    def after_train(self, runner) -> None:
        """Put the previous handlers back."""
        self._restore()

    def _restore(self) -> None:
        for signum, previous in self._previous.items():
            signal.signal(signum, previous)
        self._previous = {}

    def _on_signal(self, signum, frame) -> None:
        name = signal.Signals(signum).name
        if self.interrupted:  # a second signal: stop now
            self._restore()
            raise KeyboardInterrupt(f'{name}: stopped at once')
        self.interrupted = name
        print_log(f'{name}: saving a checkpoint after this iteration (send '
                  'it again to stop at once).', logger='current')

    def _stop_everywhere(self) -> bool:
        """Whether any rank was interrupted (every rank gets the same
        answer)."""
        if get_world_size() == 1:
            return self.interrupted is not None
        flag = torch.tensor([int(self.interrupted is not None)])
        all_reduce(flag, op='max')
        return bool(flag.item())

    def after_train_iter(self, runner, batch_idx: int, data_batch=None,
                         outputs=None) -> None:
        """Save and stop if any rank was interrupted in this iteration."""
        if not self._stop_everywhere():
            return
        self._restore()
        done = runner.iter + 1
        filename = self.filename_tmpl.format(done)
        runner.save_checkpoint(runner.work_dir, filename, by_epoch=False)
        path = osp.join(runner.work_dir, filename)
        if is_main_process():
            with open(osp.join(runner.work_dir, 'last_checkpoint'), 'w') as f:
                f.write(path)
        where = self.interrupted or 'another rank\'s signal'
        raise KeyboardInterrupt(
            f'Training interrupted ({where}) after iteration {done}; resume '
            f'with --resume {path}')
