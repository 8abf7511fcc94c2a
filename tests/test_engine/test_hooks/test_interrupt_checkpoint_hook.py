# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""MonoDGPInterruptCheckpointHook
(``engine/hooks/interrupt_checkpoint_hook.py``): Ctrl-C leaves a resumable
checkpoint; data workers ignore SIGINT and outlive a SIGTERM while
training goes on, and never hang the process's exit.

The runs train the toy mmengine model of ``training_utils`` (dropout +
random noise in the dataset, so resume equality also covers the RNG) through
the plugin's ``MonoDGPRunner``.
"""
import multiprocessing
import os
import signal
import subprocess
import sys

import numpy as np
import pytest
import torch

from checkpoint_utils import load_plain
from projects.MonoDGP.monodgp.engine import MonoDGPInterruptCheckpointHook
from model_utils import REPO
from projects.MonoDGP.monodgp.engine.hooks import interrupt_safe_worker_init
from training_utils import Recorder, make_runner


def test_ctrl_c_leaves_resumable_checkpoint(tmp_path, reference):
    first = Recorder(signal_at=5)
    previous = signal.getsignal(signal.SIGINT)
    with pytest.raises(KeyboardInterrupt, match='after iteration 5'):
        make_runner(tmp_path, first, hooks=[MonoDGPInterruptCheckpointHook()],
                    ckpt_hook=False).train()
    assert signal.getsignal(signal.SIGINT) is previous
    ckpt = tmp_path / 'interrupted_iter_5.pth'
    assert (tmp_path / 'last_checkpoint').read_text() == str(ckpt)
    meta = load_plain(ckpt)['meta']  # no pickled code
    assert (meta['epoch'], meta['iter']) == (0, 5)
    second = Recorder()
    make_runner(tmp_path, second, resume=True).train()  # auto: last_ckpt
    np.testing.assert_allclose(second.losses, reference.losses[5:],
                               rtol=0, atol=1e-6)


def test_workers_ignore_sigint_and_defer_sigterm():
    signals = (signal.SIGINT, signal.SIGTERM)
    previous, seen = [signal.getsignal(s) for s in signals], []
    try:
        interrupt_safe_worker_init(3, init_fn=seen.append,
                                   training_over=multiprocessing.Event())
        assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
        assert callable(signal.getsignal(signal.SIGTERM))
    finally:
        for signum, handler in zip(signals, previous):
            signal.signal(signum, handler)
    assert seen == [3]


#: A training whose train loader has a persistent worker, its SIGTERM sent
#: during training (from the main process, as a scheduler's to the job)
#: or not, then an exit without shutting the loader down.
WORKER_SCRIPT = """
import os, signal, sys, time
import torch
from projects.MonoDGP.monodgp.engine import MonoDGPInterruptCheckpointHook
from mmengine.registry import DefaultScope
loader = torch.utils.data.DataLoader(list(range(8)), num_workers=1,
                                     persistent_workers=True)
class Runner:
    train_dataloader = loader
hook = MonoDGPInterruptCheckpointHook()
hook.before_train(Runner())
batches = iter(loader)
next(batches)
worker = loader._iterator._workers[0]
if sys.argv[1] == 'sigterm':
    os.kill(worker.pid, signal.SIGTERM)  # during training: it lives on
    time.sleep(1)
    print('alive during training', worker.is_alive(), flush=True)
    next(batches)
if sys.argv[1] != 'crash':
    hook.after_train(Runner())
    if sys.argv[1] == 'sigterm':
        worker.join(10)
        print('exit code after training', worker.exitcode, flush=True)
else:
    raise RuntimeError('training failed')
"""


@pytest.mark.parametrize('case', ['normal', 'sigterm', 'crash'])
def test_workers_never_hang_the_exit(tmp_path, case):
    """A worker that ignored SIGTERM would hang the exit in
    multiprocessing's join of its children."""
    script = tmp_path / 'train.py'
    script.write_text(WORKER_SCRIPT)
    proc = subprocess.run([sys.executable, str(script), case], cwd=REPO,
                          env=dict(os.environ, PYTHONPATH=REPO),
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == (1 if case == 'crash' else 0), proc.stderr
    if case == 'sigterm':
        assert 'alive during training True' in proc.stdout
        assert 'exit code after training 0' in proc.stdout


def test_sigterm_leaves_resumable_checkpoint(tmp_path, reference):
    first = Recorder(signal_at=4, signum=signal.SIGTERM)
    previous = signal.getsignal(signal.SIGTERM)
    with pytest.raises(KeyboardInterrupt, match='SIGTERM.*after iteration 4'):
        make_runner(tmp_path, first, hooks=[MonoDGPInterruptCheckpointHook()],
                    ckpt_hook=False).train()
    assert signal.getsignal(signal.SIGTERM) is previous
    assert (tmp_path / 'last_checkpoint').read_text() == str(
        tmp_path / 'interrupted_iter_4.pth')
    second = Recorder()
    make_runner(tmp_path, second, resume=True).train()
    np.testing.assert_allclose(second.losses, reference.losses[4:],
                               rtol=0, atol=1e-6)


# ------------------------------------------------ two processes (gloo)
WORLD_SIZE, SIGNAL_AT = 2, 2  # 3 iterations per epoch and rank, 6 in all


def _ddp_runner(work_dir, recorder, **kwargs):
    """The toy run as one of two gloo processes (each rank its own seed,
    so that a rank resumed with another rank's RNG state diverges)."""
    return make_runner(
        work_dir, recorder, launcher='pytorch',
        cfg=dict(model_wrapper_cfg=dict(
            type='MMDistributedDataParallel', device_ids=None,
            broadcast_buffers=False)),
        randomness=dict(seed=0, diff_rank_seed=True),
        hooks=[MonoDGPInterruptCheckpointHook()], ckpt_hook=False, **kwargs)


def _ddp_worker(rank, port, out_dir):
    import os

    import torch.distributed as dist
    torch.set_num_threads(1)
    os.environ.update(MASTER_ADDR='127.0.0.1', MASTER_PORT=str(port),
                      RANK=str(rank), LOCAL_RANK=str(rank),
                      WORLD_SIZE=str(WORLD_SIZE))
    dist.init_process_group('gloo', rank=rank, world_size=WORLD_SIZE)
    try:
        out = {}
        runner = _ddp_runner(f'{out_dir}/ref', Recorder())
        runner.train()
        out['reference'] = runner.model.module.state_dict()
        # SIGTERM reaches rank 1 only, in iteration SIGNAL_AT
        recorder = Recorder(signal_at=SIGNAL_AT if rank == 1 else None,
                            signum=signal.SIGTERM)
        runner = _ddp_runner(f'{out_dir}/run', recorder)
        try:
            runner.train()
        except KeyboardInterrupt as err:
            out['stopped'] = (runner.iter, str(err))
        runner = _ddp_runner(f'{out_dir}/run', Recorder(), resume=True)
        runner.train()
        out['resumed'] = runner.model.module.state_dict()
        torch.save(out, f'{out_dir}/rank{rank}.pth')
    finally:
        dist.destroy_process_group()


def test_ddp_ranks_stop_together_and_resume_exactly(tmp_path):
    """SIGTERM on one of two ranks: both save after the same iteration, one
    checkpoint with each rank's RNG state; the resumed run's weights are
    bit for bit those of an uninterrupted run."""
    from checkpoint_utils import load_plain
    from model_utils import free_port, spawn_ranks
    spawn_ranks(_ddp_worker, (free_port(), str(tmp_path)), WORLD_SIZE,
                timeout=240)
    ranks = [load_plain(tmp_path / f'rank{r}.pth') for r in range(WORLD_SIZE)]
    for rank, out in enumerate(ranks):
        # 0-based runner.iter of the last iteration done
        assert out['stopped'][0] == SIGNAL_AT - 1, (rank, out['stopped'])
        assert f'after iteration {SIGNAL_AT}' in out['stopped'][1]
    assert 'SIGTERM' in ranks[1]['stopped'][1]
    assert "another rank's signal" in ranks[0]['stopped'][1]
    ckpt = tmp_path / 'run' / f'interrupted_iter_{SIGNAL_AT}.pth'
    states = load_plain(ckpt)['meta']['rng_state']
    assert isinstance(states, list) and len(states) == WORLD_SIZE
    assert not torch.equal(states[0]['torch'], states[1]['torch'])
    for out in ranks:
        assert out['resumed'].keys() == out['reference'].keys()
        for key, value in out['reference'].items():
            assert torch.equal(out['resumed'][key], value), key
