# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Checkpoints written by mmengine's runner load under torch >= 2.6."""
import copy

import pytest
import torch
from mmengine.model import BaseModel
from mmengine.runner import Runner
from torch.utils.data import Dataset

import projects.MonoDGP.monodgp  # noqa: F401  registers the loader
from projects.MonoDGP.monodgp import CheckpointReadError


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


def _runner_cfg(work_dir, max_epochs=2, **kwargs):
    return dict(
        model=ToyModel(),
        work_dir=str(work_dir),
        train_dataloader=dict(
            dataset=ToyDataset(),
            sampler=dict(type='DefaultSampler', shuffle=True),
            batch_size=2,
            num_workers=0,
            collate_fn=dict(type='default_collate')),
        optim_wrapper=dict(optimizer=dict(type='SGD', lr=0.1)),
        train_cfg=dict(by_epoch=True, max_epochs=max_epochs),
        default_hooks=dict(checkpoint=dict(type='CheckpointHook', interval=1)),
        randomness=dict(seed=0),
        default_scope='mmengine',
        **kwargs)


def test_torch_default_would_fail(tmp_path):
    """Guard: the plain torch default really rejects runner checkpoints."""
    runner = Runner(**_runner_cfg(tmp_path / 'a', max_epochs=1))
    runner.train()
    ckpt = tmp_path / 'a' / 'epoch_1.pth'
    if torch.__version__ < '2.6':
        pytest.skip('torch < 2.6 loads full pickles by default')
    with pytest.raises(Exception, match='[Ww]eights only load failed'):
        torch.load(str(ckpt))


def test_load_from_and_resume(tmp_path):
    runner = Runner(**_runner_cfg(tmp_path / 'a', max_epochs=1))
    runner.train()
    trained = copy.deepcopy(runner.model.state_dict())
    ckpt = str(tmp_path / 'a' / 'epoch_1.pth')

    # load_from: weights restored, training restarts at epoch 0
    runner = Runner(**_runner_cfg(tmp_path / 'b', load_from=ckpt))
    runner.load_or_resume()
    for key, value in trained.items():
        assert torch.equal(runner.model.state_dict()[key], value)
    assert runner.epoch == 0

    # resume: weights, epoch, iteration and optimizer state restored
    runner = Runner(
        **_runner_cfg(tmp_path / 'c', load_from=ckpt, resume=True))
    runner.load_or_resume()
    assert runner.epoch == 1 and runner.iter == 4
    for key, value in trained.items():
        assert torch.equal(runner.model.state_dict()[key], value)
    runner.train()
    assert runner.epoch == 2


@pytest.mark.parametrize('content', [b'', b'not a checkpoint at all'])
def test_unreadable_checkpoint_names_file(tmp_path, content):
    bad = tmp_path / 'broken.pth'
    bad.write_bytes(content)
    runner = Runner(**_runner_cfg(tmp_path / 'd', load_from=str(bad)))
    with pytest.raises(CheckpointReadError, match='broken.pth'):
        runner.load_or_resume()


def test_truncated_checkpoint_names_file(tmp_path):
    runner = Runner(**_runner_cfg(tmp_path / 'a', max_epochs=1))
    runner.train()
    data = (tmp_path / 'a' / 'epoch_1.pth').read_bytes()
    cut = tmp_path / 'cut.pth'
    cut.write_bytes(data[:len(data) // 2])
    runner = Runner(
        **_runner_cfg(tmp_path / 'e', load_from=str(cut), resume=True))
    with pytest.raises(CheckpointReadError, match='cut.pth'):
        runner.load_or_resume()
