# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""RegionDiceLoss (``losses/region_dice_loss.py``) against formulas written
from the official implementation (PuFanqi23/MonoDGP: the criterion's
region loss)."""
import pytest
import torch
import torch.nn.functional as F
from mmdet3d.registry import MODELS

import projects.MonoDGP.monodgp  # noqa: F401


def test_region_dice_loss_is_batch_dice():
    loss_fn = MODELS.build(dict(type='RegionDiceLoss'))
    probs = [torch.rand(2, 1, 4, 8), torch.rand(2, 1, 2, 4)]
    gt = torch.zeros(2, 8, 16)
    gt[0, 2:6, 3:9] = 1
    expected = 0.
    for prob in probs:
        target = F.interpolate(gt[:, None], size=prob.shape[-2:],
                               mode='bilinear', align_corners=True)
        inter = (prob.numpy() * target.numpy()).sum()
        expected += 1 - (2 * inter + 1) / (prob.sum() + target.sum() + 1)
    assert loss_fn(probs, gt).item() == pytest.approx(float(expected), 1e-6)
