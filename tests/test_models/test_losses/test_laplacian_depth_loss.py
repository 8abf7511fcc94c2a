# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""MonoDGPLaplacianDepthLoss (``losses/laplacian_depth_loss.py``) against
formulas written from the official implementation (PuFanqi23/MonoDGP:
``lib/losses/uncertainty_loss.py``)."""
import math

import pytest
import torch
from mmdet3d.registry import MODELS

import projects.MonoDGP.monodgp  # noqa: F401


def test_laplacian_depth_loss_value():
    loss_fn = MODELS.build(dict(type='MonoDGPLaplacianDepthLoss'))
    pred = torch.tensor([[10., 0.5], [20., -0.2]], dtype=torch.float64)
    target = torch.tensor([12., 19.], dtype=torch.float64)
    # the official constant 1.4142, not sqrt(2) (1e-5 relative apart)
    expected = (1.4142 * math.exp(-0.5) * 2 + 0.5 +
                1.4142 * math.exp(0.2) * 1 - 0.2) / 4
    assert loss_fn(pred, target, avg_factor=4).item() == \
        pytest.approx(expected, rel=1e-12)
