# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Shared helpers of the checkpoint tests (``tests/test_engine``,
``tests/test_integration/test_malicious_checkpoint.py``): a toy mmengine
model and the ``MonoDGPRunner`` config that trains it, and a checkpoint
whose pickle would run code."""
import pickletools
import zipfile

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


def checkpoint_globals(path):
    """Every ``module.name`` global a torch checkpoint's pickle names (what
    ``torch.serialization.get_unsafe_globals_in_checkpoint`` of torch 2.5+
    reads, for every torch: ``torch.save`` writes pickle protocol 2, whose
    globals are ``GLOBAL`` opcodes)."""
    with zipfile.ZipFile(path) as archive:
        name = next(n for n in archive.namelist() if n.endswith('data.pkl'))
        data = archive.read(name)
    return {
        arg.replace(' ', '.')
        for opcode, arg, _ in pickletools.genops(data)
        if opcode.name == 'GLOBAL'
    }


#: The modules of the globals a weights-only checkpoint of the plugin names.
PLAIN_MODULES = ('torch', 'collections', '_codecs')


def load_plain(path):
    """Load a checkpoint after checking that its pickle names no global
    outside :data:`PLAIN_MODULES` (no mmengine, numpy or builtins object:
    what plain ``torch.load(weights_only=True)`` of torch 2.4+ rebuilds;
    torch 2.1's own list lacks ``collections.Counter``)."""
    from projects.MonoDGP.monodgp.engine import load_checkpoint_file
    names = checkpoint_globals(path)
    assert names and all(
        name.split('.')[0] in PLAIN_MODULES for name in names), names
    return load_checkpoint_file(str(path))
