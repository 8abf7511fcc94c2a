# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""MonoDGPNonFiniteLossHook (``engine/hooks/nonfinite_loss_hook.py``): a
non-finite loss stops the run naming the term and the iteration, or is
skipped without touching the weights.

The runs train the toy mmengine model of ``training_utils`` through the
plugin's ``MonoDGPRunner``.
"""
import copy

import numpy as np
import pytest
import torch
from mmengine.hooks import Hook

from projects.MonoDGP.monodgp.engine import (NonFiniteLossError,
                                             MonoDGPNonFiniteLossHook)
from training_utils import TOTAL, Recorder, ToyModel, make_runner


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
