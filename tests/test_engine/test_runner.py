# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""MonoDGPRunner (``engine/runner.py``): weights-only checkpoints.

Its checkpoints name no global outside torch and ``collections`` (what
plain ``torch.load(weights_only=True)`` rebuilds from torch 2.4 on), resume
exactly, old ones (``tests/data/checkpoints/legacy_toy_epoch_1.pth``,
written by the release before weights-only files: mmengine
``HistoryBuffer``s and numpy arrays) still load, a bad file is named, and
the loaded checkpoint says which one it is.
"""
import copy
import os.path as osp

import numpy as np
import pytest
import torch
from mmengine.logging import HistoryBuffer

from checkpoint_utils import checkpoint_globals, load_plain, runner_cfg
from model_utils import DATA
from projects.MonoDGP.monodgp import CheckpointReadError, MonoDGPRunner
from projects.MonoDGP.monodgp.engine import (describe_checkpoint,
                                             from_weights_only)

LEGACY = osp.join(DATA, 'checkpoints', 'legacy_toy_epoch_1.pth')


@pytest.fixture(scope='module')
def trained(tmp_path_factory):
    """One epoch of MonoDGPRunner: (checkpoint path, trained weights)."""
    work = tmp_path_factory.mktemp('trained')
    runner = MonoDGPRunner(**runner_cfg(work, max_epochs=1))
    runner.train()
    return str(work / 'epoch_1.pth'), copy.deepcopy(runner.model.state_dict())


def test_new_checkpoints_are_weights_only(trained):
    path, weights = trained
    plain = load_plain(path)
    for key, value in weights.items():
        assert torch.equal(plain['state_dict'][key], value)
    restored = from_weights_only(plain)
    assert isinstance(restored['message_hub']['log_scalars']['train/loss'],
                      HistoryBuffer)
    assert isinstance(restored['meta']['rng_state']['numpy'][1], np.ndarray)


def test_load_from_and_resume(tmp_path, trained):
    ckpt, weights = trained
    # load_from: weights restored, training restarts at epoch 0
    runner = MonoDGPRunner(**runner_cfg(tmp_path / 'b', load_from=ckpt))
    runner.load_or_resume()
    for key, value in weights.items():
        assert torch.equal(runner.model.state_dict()[key], value)
    assert runner.epoch == 0
    # resume: weights, epoch, iteration, optimizer state and log history
    runner = MonoDGPRunner(
        **runner_cfg(tmp_path / 'c', load_from=ckpt, resume=True))
    runner.load_or_resume()
    assert runner.epoch == 1 and runner.iter == 4
    assert runner.message_hub.get_scalar('train/loss').data[0].shape == (4, )
    runner.train()
    assert runner.epoch == 2


def test_legacy_checkpoint_resumes(tmp_path):
    """A checkpoint of the previous release (HistoryBuffer, numpy)."""
    assert 'mmengine.logging.history_buffer.HistoryBuffer' in \
        checkpoint_globals(LEGACY)
    runner = MonoDGPRunner(
        **runner_cfg(tmp_path / 'l', load_from=LEGACY, resume=True))
    runner.load_or_resume()
    assert runner.epoch == 1 and runner.iter == 4
    runner.train()
    assert runner.epoch == 2


@pytest.mark.parametrize('content', [b'', b'not a checkpoint at all'])
def test_unreadable_checkpoint_names_file(tmp_path, content):
    bad = tmp_path / 'broken.pth'
    bad.write_bytes(content)
    runner = MonoDGPRunner(**runner_cfg(tmp_path / 'd', load_from=str(bad)))
    with pytest.raises(CheckpointReadError, match='broken.pth'):
        runner.load_or_resume()


def test_truncated_checkpoint_names_file(tmp_path, trained):
    data = open(trained[0], 'rb').read()
    cut = tmp_path / 'cut.pth'
    cut.write_bytes(data[:len(data) // 2])
    runner = MonoDGPRunner(
        **runner_cfg(tmp_path / 'e', load_from=str(cut), resume=True))
    with pytest.raises(CheckpointReadError, match='cut.pth'):
        runner.load_or_resume()


def test_loaded_checkpoint_says_which_one_it_is(tmp_path, trained):
    runner = MonoDGPRunner(**runner_cfg(tmp_path / 'p', load_from=trained[0]))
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
