# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""``check_checkpoint_matches`` (``engine/checkpoint_match.py``): the share
of the model's tensors a checkpoint holds."""
import pytest

from projects.MonoDGP.monodgp.engine import (ForeignCheckpointError,
                                             check_checkpoint_matches)
from training_utils import ToyModel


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
