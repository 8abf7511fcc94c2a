# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Weights-only checkpoints: ``load_checkpoint_file`` and ``MonoDGPRunner``.

The plugin's checkpoints load without running pickled code, old ones
(``tests/data/checkpoints/legacy_toy_epoch_1.pth``, written by the release
before weights-only files: mmengine ``HistoryBuffer``s and numpy arrays)
still load, new ones load with plain ``torch.load(weights_only=True)``, and
importing the plugin leaves mmengine's loaders alone.
"""
import copy
import os.path as osp
from collections import Counter

import numpy as np
import pytest
import torch
from mmengine.logging import HistoryBuffer
from mmengine.model import BaseModel
from mmengine.runner import Runner
from mmengine.runner.checkpoint import CheckpointLoader, load_from_local
from torch.utils.data import Dataset

from model_utils import DATA
from projects.MonoDGP.monodgp import (CheckpointReadError, MonoDGPRunner,
                                      UnsafeCheckpointError,
                                      load_checkpoint_file)
from projects.MonoDGP.monodgp.engine import (describe_checkpoint,
                                             from_weights_only,
                                             to_weights_only)

LEGACY = osp.join(DATA, 'checkpoints', 'legacy_toy_epoch_1.pth')


class ToyModel(BaseModel):

    def __init__(self):
        super().__init__()
        self.linear = torch.nn.Linear(2, 1)

    def forward(self, inputs, targets=None, mode='tensor'):
        pred = self.linear(inputs)
        if mode == 'loss':
            return dict(loss=((pred - targets)**2).mean())
        return pred


class ToyDataset(Dataset):
    metainfo = dict()

    def __len__(self):
        return 8

    def __getitem__(self, idx):
        x = torch.tensor([idx / 8., 1.])
        return dict(inputs=x, targets=x.sum(0, keepdim=True))


class Payload:
    """Pickles as a call that creates ``path`` when the file is loaded."""

    def __init__(self, path):
        self.path = str(path)

    def __reduce__(self):
        return (open, (self.path, 'w'))


def write_malicious(path, marker):
    """A checkpoint whose pickle would create ``marker`` when loaded."""
    torch.save(
        dict(state_dict=ToyModel().state_dict(), meta=dict(x=Payload(marker))),
        str(path))
    return str(path)


def _runner_cfg(work_dir, max_epochs=2, **kwargs):
    return dict(
        model=ToyModel(),
        work_dir=str(work_dir),
        # runners of the same second would share one MessageHub
        experiment_name=str(work_dir),
        train_dataloader=dict(
            dataset=ToyDataset(),
            sampler=dict(type='MonoDGPResumableSampler', shuffle=True),
            batch_size=2,
            num_workers=0,
            collate_fn=dict(type='default_collate')),
        optim_wrapper=dict(optimizer=dict(type='AdamW', lr=0.1)),
        train_cfg=dict(by_epoch=True, max_epochs=max_epochs),
        default_hooks=dict(checkpoint=dict(type='CheckpointHook', interval=1)),
        custom_hooks=[dict(type='MonoDGPMidEpochResumeHook')],
        randomness=dict(seed=0),
        default_scope='mmdet3d',
        **kwargs)


@pytest.fixture(scope='module')
def trained(tmp_path_factory):
    """One epoch of MonoDGPRunner: (checkpoint path, trained weights)."""
    work = tmp_path_factory.mktemp('trained')
    runner = MonoDGPRunner(**_runner_cfg(work, max_epochs=1))
    runner.train()
    return str(work / 'epoch_1.pth'), copy.deepcopy(runner.model.state_dict())


def test_importing_the_plugin_keeps_mmengine_loaders():
    assert CheckpointLoader._schemes[''] is load_from_local


def test_torch_default_rejects_mmengine_checkpoints(tmp_path):
    """Guard: plain mmengine under torch >= 2.6 cannot read its own files
    (mmengine#1655), which is why the plugin writes weights-only ones."""
    if torch.__version__ < '2.6':
        pytest.skip('torch < 2.6 loads full pickles by default')
    runner = Runner(**_runner_cfg(tmp_path / 'a', max_epochs=1))
    runner.train()
    with pytest.raises(Exception, match='[Ww]eights only load failed'):
        torch.load(str(tmp_path / 'a' / 'epoch_1.pth'))


def test_new_checkpoints_are_weights_only(trained):
    path, weights = trained
    assert torch.serialization.get_unsafe_globals_in_checkpoint(path) == []
    plain = torch.load(path, weights_only=True)
    for key, value in weights.items():
        assert torch.equal(plain['state_dict'][key], value)
    restored = from_weights_only(plain)
    assert isinstance(restored['message_hub']['log_scalars']['train/loss'],
                      HistoryBuffer)
    assert isinstance(restored['meta']['rng_state']['numpy'][1], np.ndarray)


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


def test_load_from_and_resume(tmp_path, trained):
    ckpt, weights = trained
    # load_from: weights restored, training restarts at epoch 0
    runner = MonoDGPRunner(**_runner_cfg(tmp_path / 'b', load_from=ckpt))
    runner.load_or_resume()
    for key, value in weights.items():
        assert torch.equal(runner.model.state_dict()[key], value)
    assert runner.epoch == 0
    # resume: weights, epoch, iteration, optimizer state and log history
    runner = MonoDGPRunner(
        **_runner_cfg(tmp_path / 'c', load_from=ckpt, resume=True))
    runner.load_or_resume()
    assert runner.epoch == 1 and runner.iter == 4
    assert runner.message_hub.get_scalar('train/loss').data[0].shape == (4, )
    runner.train()
    assert runner.epoch == 2


def test_legacy_checkpoint_resumes(tmp_path):
    """A checkpoint of the previous release (HistoryBuffer, numpy)."""
    globals_ = torch.serialization.get_unsafe_globals_in_checkpoint(LEGACY)
    assert 'mmengine.logging.history_buffer.HistoryBuffer' in globals_
    runner = MonoDGPRunner(
        **_runner_cfg(tmp_path / 'l', load_from=LEGACY, resume=True))
    runner.load_or_resume()
    assert runner.epoch == 1 and runner.iter == 4
    runner.train()
    assert runner.epoch == 2


def test_malicious_checkpoint_runs_nothing(tmp_path):
    marker = tmp_path / 'pwned'
    bad = write_malicious(tmp_path / 'bad.pth', marker)
    with pytest.raises(UnsafeCheckpointError,
                       match=r'bad\.pth.*open.*--trust-checkpoint'):
        load_checkpoint_file(bad)
    runner = MonoDGPRunner(**_runner_cfg(tmp_path / 'r', load_from=bad))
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


@pytest.mark.parametrize('content', [b'', b'not a checkpoint at all'])
def test_unreadable_checkpoint_names_file(tmp_path, content):
    bad = tmp_path / 'broken.pth'
    bad.write_bytes(content)
    runner = MonoDGPRunner(**_runner_cfg(tmp_path / 'd', load_from=str(bad)))
    with pytest.raises(CheckpointReadError, match='broken.pth'):
        runner.load_or_resume()


def test_truncated_checkpoint_names_file(tmp_path, trained):
    data = open(trained[0], 'rb').read()
    cut = tmp_path / 'cut.pth'
    cut.write_bytes(data[:len(data) // 2])
    runner = MonoDGPRunner(
        **_runner_cfg(tmp_path / 'e', load_from=str(cut), resume=True))
    with pytest.raises(CheckpointReadError, match='cut.pth'):
        runner.load_or_resume()


def test_loaded_checkpoint_says_which_one_it_is(tmp_path, trained):
    runner = MonoDGPRunner(**_runner_cfg(tmp_path / 'p', load_from=trained[0]))
    runner.load_or_resume()
    assert runner.checkpoint_provenance == \
        f'{trained[0]} (epoch 1, iteration 4)'
    hub = dict(runtime_info=dict(best_ckpt='/w/best_car_epoch_7.pth',
                                 best_score=22.5))
    best = describe_checkpoint(
        dict(meta=dict(epoch=7, iter=70), message_hub=hub),
        '/x/best_car_epoch_7.pth')
    assert best.endswith('(epoch 7, iteration 70; the best checkpoint of '
                         'its run: 22.5000)')
    last = describe_checkpoint(
        dict(meta=dict(epoch=9, iter=90), message_hub=hub), 'epoch_9.pth')
    assert 'not the best of its run, which was best_car_epoch_7.pth' in last
    official = describe_checkpoint(
        dict(meta=dict(official_epoch=195, official_best_result=22.71,
                       official_best_epoch=188)), 'm.pth')
    assert 'converted official checkpoint of epoch 195' in official
