# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Shared helpers of the checkpoint tests (``tests/test_engine``,
``tests/test_integration/test_malicious_checkpoint.py``): a toy mmengine
model and the ``MonoDGPRunner`` config that trains it, and a checkpoint
whose pickle would run code."""
import torch
from mmengine.model import BaseModel
from torch.utils.data import Dataset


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


def runner_cfg(work_dir, max_epochs=2, **kwargs):
    """``MonoDGPRunner`` arguments that train the toy model."""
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
