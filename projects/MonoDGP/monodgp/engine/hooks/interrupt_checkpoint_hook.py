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
SIGCHLD handler) instead of saving. The hook wraps the train dataloader's
``worker_init_fn`` (:func:`interrupt_safe_worker_init`): a worker ignores
SIGINT, and outlives a SIGTERM only while training goes on; once the hook
says training is over (after training, after the interrupt's checkpoint, or
at exit), a SIGTERM ends it as usual and a deferred one ends it then. So
the SIGTERM with which torch and multiprocessing stop workers still works
(a worker that ignored it would hang the process's exit in
multiprocessing's join). ``IterBasedTrainLoop`` starts its workers before
``before_train``, so there this applies from its second pass.
"""
import atexit
import multiprocessing
import os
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

__all__ = ['MonoDGPInterruptCheckpointHook', 'interrupt_safe_worker_init',
           'INTERRUPT_SIGNALS']

#: The signals that make the hook save and stop.
INTERRUPT_SIGNALS = (signal.SIGINT, signal.SIGTERM)


def interrupt_safe_worker_init(worker_id: int,
                               init_fn: Optional[Callable] = None,
                               training_over=None) -> None:
    """Make a dataloader worker ignore SIGINT and outlive a SIGTERM until
    ``training_over`` is set, then run ``init_fn``.

    Args:
        worker_id (int): Worker id, passed on to ``init_fn``.
        init_fn (callable, optional): The loader's own ``worker_init_fn``.
        training_over (multiprocessing.Event, optional): Set by the main
            process when training has stopped; None: SIGTERM keeps its
            default action.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if training_over is not None:
        signal.signal(signal.SIGTERM,
                      partial(_worker_sigterm, training_over=training_over))
    if init_fn is not None:
        init_fn(worker_id)


def _worker_sigterm(signum, frame, training_over) -> None:
    """A worker's SIGTERM: as usual once training is over, else when it
    is (exit status 0, which torch's SIGCHLD handler accepts)."""
    if training_over.is_set():
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        os.kill(os.getpid(), signal.SIGTERM)
        return
    threading.Thread(target=_exit_when_set, args=(training_over, ),
                     daemon=True).start()


def _exit_when_set(event) -> None:
    event.wait()
    os._exit(0)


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
        self._training_over = None
        self._wrapped = None  # (loader, its own worker_init_fn)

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
            context = loader.multiprocessing_context or multiprocessing
            if isinstance(context, str):
                context = multiprocessing.get_context(context)
            self._training_over = context.Event()
            # also when training ends in an exception (before
            # multiprocessing's own exit handler, registered earlier)
            atexit.register(self._training_over.set)
            self._wrapped = (loader, loader.worker_init_fn)
            loader.worker_init_fn = partial(
                interrupt_safe_worker_init, init_fn=loader.worker_init_fn,
                training_over=self._training_over)

    def after_train(self, runner) -> None:
        """Put the previous handlers back; the workers may end."""
        self._restore()
        self._end_training()

    def _end_training(self) -> None:
        if self._training_over is not None:
            self._training_over.set()
            atexit.unregister(self._training_over.set)
            self._training_over = None
        if self._wrapped is not None:  # running workers keep theirs
            (loader, original), self._wrapped = self._wrapped, None
            loader.worker_init_fn = original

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
        self._end_training()
        where = self.interrupted or 'another rank\'s signal'
        raise KeyboardInterrupt(
            f'Training interrupted ({where}) after iteration {done}; resume '
            f'with --resume {path}')
