# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""MonoDGPCheckpointMatchHook (``engine/hooks/checkpoint_match_hook.py``): a
foreign or truncated ``load_from`` checkpoint fails loudly.

The runs train the toy mmengine model of ``training_utils`` through the
plugin's ``MonoDGPRunner``.
"""
import pytest
import torch

from projects.MonoDGP.monodgp import CheckpointReadError
from projects.MonoDGP.monodgp.engine import (MonoDGPCheckpointMatchHook,
                                             ForeignCheckpointError)
from training_utils import Recorder, Stop, make_runner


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
