# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""MonoDGPResumableSampler (``datasets/samplers/resumable_sampler.py``): it
skips the consumed part of an epoch once; mmengine's DefaultSampler restarts
the epoch.

The runs train the toy mmengine model of ``training_utils`` (dropout +
random noise in the dataset, so resume equality also covers the RNG) through
the plugin's ``MonoDGPRunner``.
"""
import pytest
from mmengine.dataset import DefaultSampler
from mmengine.hooks import Hook

from projects.MonoDGP.monodgp.datasets import MonoDGPResumableSampler
from projects.MonoDGP.monodgp.engine import MonoDGPMidEpochResumeHook
from training_utils import (NUM_SAMPLES, TOTAL, Recorder, Stop, ToyDataset,
                            make_runner)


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
