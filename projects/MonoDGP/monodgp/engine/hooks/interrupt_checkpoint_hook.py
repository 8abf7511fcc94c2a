# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Write a resumable checkpoint when training is interrupted with Ctrl-C.

mmengine's runner calls no hook when ``KeyboardInterrupt`` escapes
``train_step``, so the last checkpoint is whatever ``CheckpointHook`` wrote
last. :class:`MonoDGPInterruptCheckpointHook` installs a SIGINT handler for the
duration of ``runner.train()``: the first Ctrl-C only sets a flag, the
running iteration finishes, and the hook (run last in ``after_train_iter``,
after the parameter schedulers stepped) saves
``interrupted_iter_{N}.pth``, points ``work_dir/last_checkpoint`` at it (so
``tools/train.py --resume`` picks it) and raises ``KeyboardInterrupt``. A
second Ctrl-C interrupts at once, as without the hook.

A terminal's Ctrl-C also reaches the dataloader workers, which exit on it,
and the main process would then fail on its next batch with "DataLoader
worker exited unexpectedly" instead of saving: the hook makes the workers
of the train dataloader ignore SIGINT (wrapping its ``worker_init_fn``;
the main process still stops them). ``IterBasedTrainLoop`` starts its
workers before ``before_train``, so there this applies from its second pass.
"""
import os.path as osp
import signal
import threading
from functools import partial
from typing import Callable, Optional

from mmdet3d.registry import HOOKS
from mmengine.dist import is_main_process
from mmengine.hooks import Hook
from mmengine.logging import print_log

__all__ = ['MonoDGPInterruptCheckpointHook', 'worker_init_ignoring_sigint']


def worker_init_ignoring_sigint(worker_id: int,
                                init_fn: Optional[Callable] = None) -> None:
    """Make a dataloader worker ignore SIGINT, then run ``init_fn``.

    Args:
        worker_id (int): Worker id, passed on to ``init_fn``.
        init_fn (callable, optional): The loader's own ``worker_init_fn``.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if init_fn is not None:
        init_fn(worker_id)


@HOOKS.register_module()
class MonoDGPInterruptCheckpointHook(Hook):
    """Save a checkpoint at the end of the iteration Ctrl-C arrived in.

    Args:
        filename_tmpl (str): Checkpoint name, formatted with the number of
            iterations done. Defaults to ``'interrupted_iter_{}.pth'``.
    """

    priority = 'LOWEST'

    def __init__(self, filename_tmpl: str = 'interrupted_iter_{}.pth'):
        self.filename_tmpl = filename_tmpl
        self.interrupted = False
        self._previous = None

    def before_train(self, runner) -> None:
        """Install the SIGINT handler (main thread only)."""
        self.interrupted = False
        if threading.current_thread() is not threading.main_thread():
            return
        self._previous = signal.signal(signal.SIGINT, self._on_sigint)
        loader = runner.train_dataloader
        if getattr(loader, 'num_workers', 0) > 0:
            loader.worker_init_fn = partial(
                worker_init_ignoring_sigint, init_fn=loader.worker_init_fn)

    def after_train(self, runner) -> None:
        """Put the previous SIGINT handler back."""
        self._restore()

    def _restore(self) -> None:
        if self._previous is not None:
            signal.signal(signal.SIGINT, self._previous)
            self._previous = None

    def _on_sigint(self, signum, frame) -> None:
        if self.interrupted:  # second Ctrl-C: stop now
            self._restore()
            raise KeyboardInterrupt
        self.interrupted = True
        print_log('Ctrl-C: saving a checkpoint after this iteration (press '
                  'again to stop at once).', logger='current')

    def after_train_iter(self, runner, batch_idx: int, data_batch=None,
                         outputs=None) -> None:
        """Save and stop if Ctrl-C arrived during this iteration."""
        if not self.interrupted:
            return
        self._restore()
        done = runner.iter + 1
        filename = self.filename_tmpl.format(done)
        runner.save_checkpoint(runner.work_dir, filename, by_epoch=False)
        path = osp.join(runner.work_dir, filename)
        if is_main_process():
            with open(osp.join(runner.work_dir, 'last_checkpoint'), 'w') as f:
                f.write(path)
        raise KeyboardInterrupt(
            f'Training interrupted after iteration {done}; resume with '
            f'--resume {path}')
