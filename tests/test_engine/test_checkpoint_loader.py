# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Weights-only checkpoint reading (``engine/checkpoint_loader.py``):
``load_checkpoint_file`` runs no pickled code, ``to_weights_only`` /
``from_weights_only`` round trip exactly, and importing the plugin leaves
mmengine's loaders alone."""
from collections import Counter, OrderedDict

import numpy as np
import pytest
import torch
from mmengine.logging import HistoryBuffer
from mmengine.runner import Runner
from mmengine.runner.checkpoint import CheckpointLoader, load_from_local
from mmengine.utils import digit_version

from checkpoint_utils import runner_cfg, write_malicious
from projects.MonoDGP.monodgp import (MonoDGPRunner, UnsafeCheckpointError,
                                      load_checkpoint_file)
from projects.MonoDGP.monodgp.engine import from_weights_only, to_weights_only
from projects.MonoDGP.monodgp.engine.checkpoint_loader import \
    TORCH_HAS_SAFE_GLOBALS


def test_importing_the_plugin_keeps_mmengine_loaders():
    assert CheckpointLoader._schemes[''] is load_from_local


def test_torch_default_rejects_mmengine_checkpoints(tmp_path):
    """Guard: plain mmengine under torch >= 2.6 cannot read its own files
    (mmengine#1655), which is why the plugin writes weights-only ones."""
    if digit_version(torch.__version__) < digit_version('2.6.0'):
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


#: both readers: torch's weights-only unpickler with ``safe_globals``
#: (torch 2.5+ only) and the restricted unpickler of older torch
READERS = [
    pytest.param(False, marks=pytest.mark.skipif(
        not TORCH_HAS_SAFE_GLOBALS, reason='torch < 2.5: no safe_globals')),
    True
]


@pytest.mark.parametrize('restricted', READERS)
def test_both_readers_rebuild_the_allowed_types(tmp_path, restricted):
    state = dict(
        weights=OrderedDict(w=torch.arange(4.), flag=torch.ones(2).bool(),
                            half=torch.ones(3, dtype=torch.bfloat16)),
        buf=HistoryBuffer([1.5], [1]), eta=np.float64(2.5),
        rng=np.random.get_state(), device=torch.device('cpu'),
        milestones=Counter({3: 1}), name=b'bytes')
    path = tmp_path / 'ok.pth'
    torch.save(state, str(path))
    back = load_checkpoint_file(str(path), restricted=restricted)
    assert back['milestones'] == state['milestones']
    assert back['device'] == state['device'] and back['name'] == b'bytes'
    assert back['eta'] == 2.5 and back['rng'][0] == 'MT19937'
    np.testing.assert_array_equal(back['rng'][1], state['rng'][1])
    assert isinstance(back['buf'], HistoryBuffer)
    for key, value in state['weights'].items():
        assert torch.equal(back['weights'][key], value)
        assert back['weights'][key].dtype == value.dtype


@pytest.mark.parametrize('restricted', READERS)
def test_malicious_checkpoint_runs_nothing(tmp_path, restricted):
    marker = tmp_path / 'pwned'
    bad = write_malicious(tmp_path / 'bad.pth', marker)
    with pytest.raises(UnsafeCheckpointError,
                       match=r'bad\.pth.*open.*--trust-checkpoint'):
        load_checkpoint_file(bad, restricted=restricted)
    assert not marker.exists()
    runner = MonoDGPRunner(**runner_cfg(tmp_path / 'r', load_from=bad))
    with pytest.raises(UnsafeCheckpointError, match=r'bad\.pth'):
        runner.load_or_resume()
    assert not marker.exists()
    # the explicit flag reads a trusted file with the full pickle
    with pytest.warns(UserWarning, match='full pickle'):
        load_checkpoint_file(bad, trusted=True)
    assert marker.exists()


@pytest.mark.parametrize('restricted', READERS)
def test_restricted_getattr_refuses_other_attributes(tmp_path, restricted):

    class Fetch:

        def __reduce__(self):
            return (getattr, (HistoryBuffer, 'update'))

    path = tmp_path / 'getattr.pth'
    torch.save(dict(x=Fetch()), str(path))
    with pytest.raises(UnsafeCheckpointError, match='builtins.getattr'):
        load_checkpoint_file(str(path), restricted=restricted)
