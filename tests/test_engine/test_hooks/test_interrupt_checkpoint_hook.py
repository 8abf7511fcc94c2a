# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""MonoDGPInterruptCheckpointHook
(``engine/hooks/interrupt_checkpoint_hook.py``): Ctrl-C leaves a resumable
checkpoint; data workers ignore SIGINT.

The runs train the toy mmengine model of ``training_utils`` (dropout +
random noise in the dataset, so resume equality also covers the RNG) through
the plugin's ``MonoDGPRunner``.
"""
import signal

import numpy as np
import pytest
import torch

from projects.MonoDGP.monodgp.engine import MonoDGPInterruptCheckpointHook
from projects.MonoDGP.monodgp.engine.hooks import worker_init_ignoring_sigint
from training_utils import Recorder, make_runner


def test_ctrl_c_leaves_resumable_checkpoint(tmp_path, reference):
    first = Recorder(sigint_at=5)
    previous = signal.getsignal(signal.SIGINT)
    with pytest.raises(KeyboardInterrupt, match='after iteration 5'):
        make_runner(tmp_path, first, hooks=[MonoDGPInterruptCheckpointHook()],
                    ckpt_hook=False).train()
    assert signal.getsignal(signal.SIGINT) is previous
    ckpt = tmp_path / 'interrupted_iter_5.pth'
    assert (tmp_path / 'last_checkpoint').read_text() == str(ckpt)
    meta = torch.load(ckpt, weights_only=True)['meta']  # no pickled code
    assert (meta['epoch'], meta['iter']) == (0, 5)
    second = Recorder()
    make_runner(tmp_path, second, resume=True).train()  # auto: last_ckpt
    np.testing.assert_allclose(second.losses, reference.losses[5:],
                               rtol=0, atol=1e-6)


def test_workers_ignore_sigint():
    previous, seen = signal.getsignal(signal.SIGINT), []
    try:
        worker_init_ignoring_sigint(3, init_fn=seen.append)
        assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
    finally:
        signal.signal(signal.SIGINT, previous)
    assert seen == [3]
