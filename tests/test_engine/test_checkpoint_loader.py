# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Weights-only checkpoint reading (``engine/checkpoint_loader.py``):
``load_checkpoint_file`` runs no pickled code, ``to_weights_only`` /
``from_weights_only`` round trip exactly, and importing the plugin leaves
mmengine's loaders alone."""
from collections import Counter

import numpy as np
import pytest
import torch
from mmengine.logging import HistoryBuffer
from mmengine.runner import Runner
from mmengine.runner.checkpoint import CheckpointLoader, load_from_local

from checkpoint_utils import runner_cfg, write_malicious
from projects.MonoDGP.monodgp import (MonoDGPRunner, UnsafeCheckpointError,
                                      load_checkpoint_file)
from projects.MonoDGP.monodgp.engine import from_weights_only, to_weights_only


def test_importing_the_plugin_keeps_mmengine_loaders():
    assert CheckpointLoader._schemes[''] is load_from_local


def test_torch_default_rejects_mmengine_checkpoints(tmp_path):
    """Guard: plain mmengine under torch >= 2.6 cannot read its own files
    (mmengine#1655), which is why the plugin writes weights-only ones."""
    if torch.__version__ < '2.6':
        pytest.skip('torch < 2.6 loads full pickles by default')
    runner = Runner(**runner_cfg(tmp_path / 'a', max_epochs=1))
    runner.train()
    with pytest.raises(Exception, match='[Ww]eights only load failed'):
        torch.load(str(tmp_path / 'a' / 'epoch_1.pth'))


def test_weights_only_round_trip_is_exact():
    buffer = HistoryBuffer([1.5, 2.5], [1, 2], max_length=7)
    state = dict(
        buf=buffer,
        rng=np.random.get_state(),
        eta=np.float64(3.25),
        seq=(np.arange(3, dtype=np.int16), [np.uint32(4)]),
        milestones=Counter({85: 1, 125: 2}))
    back = from_weights_only(to_weights_only(state))
    assert back['milestones'] == state['milestones']
    assert type(back['milestones']) is Counter
    assert isinstance(back['buf'], HistoryBuffer)
    np.testing.assert_array_equal(back['buf']._log_history, [1.5, 2.5])
    np.testing.assert_array_equal(back['buf']._count_history, [1, 2])
    assert back['buf'].max_length == 7
    assert back['rng'][0] == 'MT19937' and back['rng'][2:] == state['rng'][2:]
    assert back['rng'][1].dtype == np.uint32
    np.testing.assert_array_equal(back['rng'][1], state['rng'][1])
    assert back['eta'] == 3.25 and type(back['eta']) is float
    assert back['seq'][0].dtype == np.int16 and back['seq'][1] == [4]


def test_malicious_checkpoint_runs_nothing(tmp_path):
    marker = tmp_path / 'pwned'
    bad = write_malicious(tmp_path / 'bad.pth', marker)
    with pytest.raises(UnsafeCheckpointError,
                       match=r'bad\.pth.*open.*--trust-checkpoint'):
        load_checkpoint_file(bad)
    runner = MonoDGPRunner(**runner_cfg(tmp_path / 'r', load_from=bad))
    with pytest.raises(UnsafeCheckpointError, match=r'bad\.pth'):
        runner.load_or_resume()
    assert not marker.exists()
    # the explicit flag reads a trusted file with the full pickle
    with pytest.warns(UserWarning, match='full pickle'):
        load_checkpoint_file(bad, trusted=True)
    assert marker.exists()


def test_restricted_getattr_refuses_other_attributes(tmp_path):

    class Fetch:

        def __reduce__(self):
            return (getattr, (HistoryBuffer, 'update'))

    path = tmp_path / 'getattr.pth'
    torch.save(dict(x=Fetch()), str(path))
    with pytest.raises(UnsafeCheckpointError, match='builtins.getattr'):
        load_checkpoint_file(str(path))
