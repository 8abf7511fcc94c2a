# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Training faults: non-finite losses, Ctrl-C, mid-epoch resume, bad files.

The default tier trains a toy mmengine model (dropout + random noise in the
dataset, so resume equality also covers the RNG) through the plugin's
``MonoDGPRunner`` (mmengine's runner with weights-only checkpoints);
the slow tier resumes the real MonoDGP (ResNet-18, 128x256 synthetic
images).
"""
import copy
import signal
import uuid

import numpy as np
import pytest
import torch
from mmengine.dataset import DefaultSampler
from mmengine.hooks import Hook
from mmengine.logging import MessageHub
from mmengine.model import BaseModel
from torch.utils.data import Dataset

from projects.MonoDGP.monodgp import CheckpointReadError, MonoDGPRunner
from projects.MonoDGP.monodgp.datasets import MonoDGPResumableSampler
from projects.MonoDGP.monodgp.engine import (MonoDGPCheckpointMatchHook,
                                             ForeignCheckpointError,
                                             MonoDGPInterruptCheckpointHook,
                                             MonoDGPMidEpochResumeHook,
                                             NonFiniteLossError,
                                             MonoDGPNonFiniteLossHook,
                                             check_checkpoint_matches)
from projects.MonoDGP.monodgp.engine.hooks import worker_init_ignoring_sigint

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
    """Records losses and batch indices; can kill the run or send SIGINT."""

    priority = 'LOWEST'

    def __init__(self, stop_after=None, sigint_at=None):
        self.losses, self.batches = [], []
        self.stop_after, self.sigint_at = stop_after, sigint_at

    def before_train_iter(self, runner, batch_idx, data_batch=None):
        if 'idx' in data_batch:
            self.batches.append(data_batch['idx'].tolist())
        else:
            self.batches.append(
                [s.sample_idx for s in data_batch['data_samples']])
        if self.sigint_at == runner.iter + 1:
            signal.raise_signal(signal.SIGINT)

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
        randomness=dict(seed=0),
        **kwargs)


@pytest.fixture(scope='module')
def reference(tmp_path_factory):
    """Losses and batches of the uninterrupted run."""
    recorder = Recorder()
    make_runner(tmp_path_factory.mktemp('ref'), recorder).train()
    assert len(recorder.losses) == TOTAL
    return recorder


@pytest.mark.parametrize('stop_after', [3, 6, 8])
def test_resume_mid_epoch_continues_exactly(tmp_path, reference, stop_after):
    first = Recorder(stop_after=stop_after)
    with pytest.raises(Stop):
        make_runner(tmp_path, first).train()
    assert first.losses == reference.losses[:stop_after]
    second = Recorder()
    runner = make_runner(tmp_path, second, resume=True)
    runner.train()
    assert runner.iter == TOTAL
    assert second.batches == reference.batches[stop_after:]
    np.testing.assert_allclose(second.losses, reference.losses[stop_after:],
                               rtol=0, atol=1e-6)
    assert runner.optim_wrapper.get_lr()['lr'] == pytest.approx([5e-4])


def test_resume_from_epoch_end_continues_exactly(tmp_path, reference):
    first = Recorder(stop_after=8)
    with pytest.raises(Stop):
        make_runner(tmp_path, first, ckpt_by_epoch=True).train()
    second = Recorder()
    make_runner(tmp_path, second, ckpt_by_epoch=True, resume=True).train()
    assert second.batches == reference.batches[6:]
    np.testing.assert_allclose(second.losses, reference.losses[6:],
                               rtol=0, atol=1e-6)


def test_mmengine_default_sampler_restarts_the_epoch(tmp_path):
    """What mmengine 0.10.7 does without MonoDGPResumableSampler."""
    first = Recorder(stop_after=3)
    with pytest.raises(Stop):
        make_runner(tmp_path, first, sampler='DefaultSampler').train()
    second = Recorder()
    runner = make_runner(tmp_path, second, sampler='DefaultSampler',
                         resume=True)
    assert isinstance(runner.train_dataloader.sampler, DefaultSampler)
    runner.train()
    assert second.batches[:3] == first.batches  # epoch 1 seen again
    assert runner.iter == TOTAL + 3


def test_nan_loss_stops_with_term_and_iteration(tmp_path):
    recorder = Recorder()
    runner = make_runner(tmp_path, recorder, model=ToyModel(nan_at=4),
                         hooks=[dict(type='MonoDGPNonFiniteLossHook')])
    with pytest.raises(NonFiniteLossError,
                       match=r'iteration 5 .*loss_b=nan') as err:
        runner.train()
    assert 'loss_a' not in str(err.value)
    assert len(recorder.losses) == 4
    assert all(torch.isfinite(p).all() for p in runner.model.parameters())


class WeightProbe(Hook):
    """Copies the weights around the 0-based iteration ``at``."""

    priority = 'HIGHEST'

    def __init__(self, at):
        self.at, self.before, self.after = at, None, None

    def before_train_iter(self, runner, batch_idx, data_batch=None):
        if runner.iter == self.at:
            self.before = copy.deepcopy(runner.model.state_dict())

    def after_train_iter(self, runner, batch_idx, data_batch=None,
                         outputs=None):
        if runner.iter == self.at:
            self.after = copy.deepcopy(runner.model.state_dict())


def test_nan_loss_skipped_keeps_weights(tmp_path):
    probe, recorder = WeightProbe(at=4), Recorder()
    skip_hook = MonoDGPNonFiniteLossHook(skip=True)
    runner = make_runner(tmp_path, recorder, model=ToyModel(nan_at=4),
                         hooks=[skip_hook, probe])
    runner.train()
    assert runner.iter == TOTAL and skip_hook.skipped_iters == [4]
    for key, value in probe.before.items():
        assert torch.equal(value, probe.after[key]), key
    assert np.isnan(recorder.losses[4])
    assert np.isfinite(recorder.losses[5:]).all()
    assert all(torch.isfinite(p).all() for p in runner.model.parameters())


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


def test_foreign_checkpoint_fails_loudly(tmp_path):
    path = tmp_path / 'foreign.pth'
    torch.save({'state_dict': {'backbone.conv1.weight': torch.zeros(3)}},
               path)
    runner = make_runner(tmp_path, Recorder(), load_from=str(path),
                         hooks=[dict(type='MonoDGPCheckpointMatchHook')])
    with pytest.raises(ForeignCheckpointError,
                       match=r'foreign\.pth is not a checkpoint .* only 0 '
                       r'of the model\'s 4'):
        runner.train()


def test_check_checkpoint_matches_counts():
    model = ToyModel()
    state = {f'module.{k}': v for k, v in model.state_dict().items()}
    assert check_checkpoint_matches(model, dict(state_dict=state)) == 4
    del state['module.net.3.bias']
    assert check_checkpoint_matches(model, state, min_ratio=0.5) == 3
    with pytest.raises(ForeignCheckpointError, match='holds a list'):
        check_checkpoint_matches(model, [1, 2], 'x.pth')
    with pytest.raises(ForeignCheckpointError, match='only 3 of'):
        check_checkpoint_matches(model, state, min_ratio=1.0)


@pytest.mark.parametrize('keep', [0.1, 0.5])  # 0.5: torch raises OSError
def test_truncated_checkpoint_fails_loudly(tmp_path, keep):
    first = Recorder(stop_after=2)
    with pytest.raises(Stop):
        make_runner(tmp_path, first).train()
    data = (tmp_path / 'iter_2.pth').read_bytes()
    path = tmp_path / 'truncated.pth'
    path.write_bytes(data[:int(len(data) * keep)])
    runner = make_runner(tmp_path / 'new', Recorder(), load_from=str(path),
                         hooks=[MonoDGPCheckpointMatchHook()])
    with pytest.raises(CheckpointReadError, match='truncated.pth'):
        runner.train()


def test_resumable_sampler_skips_once():
    sampler = MonoDGPResumableSampler(ToyDataset(), shuffle=True, seed=3)
    full = list(sampler)
    sampler.resume_from(5)
    assert list(sampler) == full[5:]
    assert list(sampler) == full and len(sampler) == NUM_SAMPLES
    calls = []
    sampler.resume_from(2, on_start=lambda: calls.append(len(calls)))
    assert calls == []  # called when the pass starts, not before
    assert list(sampler) == full[2:] and calls == [0]
    assert list(sampler) == full and calls == [0]
    assert isinstance(MonoDGPMidEpochResumeHook(), Hook)


class SyntheticMonoDataset(Dataset):
    """The synthetic samples of ``model_utils`` as packed dataset items."""

    def __init__(self, num=3, shape=(64, 128)):
        from model_utils import make_sample
        self.samples = [make_sample(1 + i % 3, shape, seed=i)
                        for i in range(num)]
        gen = torch.Generator().manual_seed(0)
        self.imgs = torch.randint(0, 256, (num, 3, *shape), generator=gen,
                                  dtype=torch.uint8)

    def __len__(self):
        return len(self.samples)

    def __getitem__(self, idx):
        return dict(inputs=dict(img=self.imgs[idx].clone()),
                    data_samples=copy.deepcopy(self.samples[idx]))


def _monodgp():
    from mmdet3d.registry import MODELS
    from model_utils import model_cfg, set_scope
    set_scope()
    torch.manual_seed(0)  # the same initial weights in every run
    cfg = model_cfg()
    cfg.backbone.depth = 18
    model = MODELS.build(cfg)
    model.init_weights()
    return model


@pytest.mark.slow
def test_monodgp_resume_mid_epoch_continues_exactly(tmp_path):
    """Real MonoDGP (dropout 0.1), one epoch of 3: killed after 1."""
    kwargs = dict(dataset=SyntheticMonoDataset(), collate='pseudo_collate',
                  optimizer=dict(type='AdamW', lr=2e-4, weight_decay=1e-4),
                  batch_size=1, max_epochs=1)
    reference = Recorder()
    make_runner(tmp_path / 'ref', reference, model=_monodgp(),
                **kwargs).train()
    first = Recorder(stop_after=1)
    with pytest.raises(Stop):
        make_runner(tmp_path / 'run', first, model=_monodgp(),
                    **kwargs).train()
    second = Recorder()
    make_runner(tmp_path / 'run', second, model=_monodgp(), resume=True,
                **kwargs).train()
    assert len(reference.losses) == 3
    assert first.losses == reference.losses[:1]
    assert second.batches == reference.batches[1:]
    np.testing.assert_allclose(second.losses, reference.losses[1:],
                               rtol=0, atol=1e-6)
