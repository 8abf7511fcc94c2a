# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Shared helpers of the training-fault tests (``tests/test_engine``,
``tests/test_datasets/test_samplers``): a toy mmengine model (dropout +
random noise in the dataset, so resume equality also covers the RNG) trained
through the plugin's ``MonoDGPRunner`` (mmengine's runner with weights-only
checkpoints), and a hook recording its losses and batches."""
import signal
import uuid

import numpy as np
import torch
from mmengine.hooks import Hook
from mmengine.logging import MessageHub
from mmengine.model import BaseModel
from torch.utils.data import Dataset

from projects.MonoDGP.monodgp import MonoDGPRunner

NUM_SAMPLES, BATCH, EPOCHS = 12, 2, 2  # 6 iterations per epoch, 12 in all
TOTAL = NUM_SAMPLES // BATCH * EPOCHS


class ToyDataset(Dataset):
    """Fixed points plus numpy noise (an 'augmentation' that uses the RNG)."""

    def __init__(self):
        gen = torch.Generator().manual_seed(0)
        self.x = torch.randn(NUM_SAMPLES, 4, generator=gen)
        self.y = torch.randn(NUM_SAMPLES, 2, generator=gen)

    def __len__(self):
        return NUM_SAMPLES

    def __getitem__(self, idx):
        noise = torch.from_numpy(np.random.randn(4).astype(np.float32))
        return dict(x=self.x[idx] + 0.01 * noise, y=self.y[idx],
                    idx=torch.tensor(idx))


class ToyModel(BaseModel):
    """Two loss terms; ``loss_b`` is NaN at the 0-based ``nan_at`` iter."""

    def __init__(self, nan_at=None):
        super().__init__()
        self.net = torch.nn.Sequential(
            torch.nn.Linear(4, 8), torch.nn.ReLU(), torch.nn.Dropout(0.2),
            torch.nn.Linear(8, 2))
        self.nan_at = nan_at

    def forward(self, x, y, idx=None, mode='loss'):
        out = self.net(x)
        loss_b = (out - y).abs().mean()
        if self.nan_at == MessageHub.get_current_instance().get_info('iter'):
            loss_b = loss_b * float('nan')
        return dict(loss_a=((out - y)**2).mean(), loss_b=loss_b)


class Stop(Exception):
    """Raised by :class:`Recorder` to kill a run."""


class Recorder(Hook):
    """Records losses and batch indices; can kill the run or send itself
    ``signum`` (SIGINT by default) in iteration ``signal_at`` (1-based)."""

    priority = 'LOWEST'

    def __init__(self, stop_after=None, signal_at=None,
                 signum=signal.SIGINT):
        self.losses, self.batches = [], []
        self.stop_after, self.signal_at = stop_after, signal_at
        self.signum = signum

    def before_train_iter(self, runner, batch_idx, data_batch=None):
        if 'idx' in data_batch:
            self.batches.append(data_batch['idx'].tolist())
        else:
            self.batches.append(
                [s.sample_idx for s in data_batch['data_samples']])
        if self.signal_at == runner.iter + 1:
            signal.raise_signal(self.signum)

    def after_train_iter(self, runner, batch_idx, data_batch=None,
                         outputs=None):
        self.losses.append(float(outputs['loss'].detach()))
        if self.stop_after == runner.iter + 1:
            raise Stop


def make_runner(work_dir,
                recorder,
                model=None,
                sampler='MonoDGPResumableSampler',
                hooks=(),
                ckpt_hook=True,
                ckpt_by_epoch=False,
                dataset=None,
                collate='default_collate',
                optimizer=None,
                batch_size=BATCH,
                max_epochs=EPOCHS,
                **kwargs):
    """A Runner of the toy (or given) model; every run starts alike."""
    torch.manual_seed(123)  # model init differs from the seeded run
    return MonoDGPRunner(
        model=model or ToyModel(),
        work_dir=str(work_dir),
        experiment_name=uuid.uuid4().hex,
        default_scope='mmdet3d',
        train_dataloader=dict(
            dataset=dataset or ToyDataset(),
            sampler=dict(type=sampler, shuffle=True),
            batch_size=batch_size,
            num_workers=0,
            collate_fn=dict(type=collate)),
        optim_wrapper=dict(
            optimizer=optimizer or dict(type='SGD', lr=0.05, momentum=0.9)),
        param_scheduler=dict(
            type='MultiStepLR', milestones=[4, 9], by_epoch=False),
        train_cfg=dict(by_epoch=True, max_epochs=max_epochs),
        default_hooks=dict(
            checkpoint=dict(
                type='CheckpointHook', interval=1, by_epoch=ckpt_by_epoch)
            if ckpt_hook else None,
            logger=dict(type='LoggerHook', interval=100)),
        custom_hooks=[
            dict(type='MonoDGPMidEpochResumeHook'), recorder, *hooks
        ],
        **dict(dict(randomness=dict(seed=0)), **kwargs))
