# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""MonoDGPDimAwareL1Loss (``losses/dim_aware_l1_loss.py``), and in the same
test MonoDGPHeadingBinLoss (``losses/heading_bin_loss.py``), against
formulas written from the official implementation (PuFanqi23/MonoDGP:
``lib/losses/dim_aware_loss.py`` and the criterion's heading loss)."""
import math

import pytest
import torch
from mmdet3d.registry import MODELS

import projects.MonoDGP.monodgp  # noqa: F401


def test_dim_aware_and_heading_losses():
    dim = MODELS.build(dict(type='MonoDGPDimAwareL1Loss'))
    pred = torch.tensor([[1.6, 1.6, 4.0]])
    gt = torch.tensor([[1.5, 1.6, 3.8]])
    err = (pred - gt).abs()
    rel = err / gt
    expected = (rel * err.mean() / rel.mean()).sum() / 2
    assert dim(pred, gt, avg_factor=2).item() == pytest.approx(
        expected.item(), rel=1e-6)
    heading = MODELS.build(dict(type='MonoDGPHeadingBinLoss'))
    logits = torch.zeros(1, 24)
    logits[0, 12 + 3] = 0.1
    expected = math.log(12) + abs(0.1 - 0.05)
    assert heading(logits, torch.tensor([3]), torch.tensor([0.05])).item() \
        == pytest.approx(expected, rel=1e-6)
