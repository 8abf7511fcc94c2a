# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""MonoDGPDepthMapFocalLoss (``losses/depth_map_focal_loss.py``) against
formulas written from the official implementation (PuFanqi23/MonoDGP:
``lib/models/monodgp/depth_predictor/ddn_loss``)."""
import math

import pytest
import torch
from mmdet3d.registry import MODELS

import projects.MonoDGP.monodgp  # noqa: F401


def test_depth_map_focal_loss_hand_example():
    loss_fn = MODELS.build(dict(type='MonoDGPDepthMapFocalLoss', num_bins=80))
    logits = torch.zeros(1, 81, 2, 2)  # uniform: p = 1/81 everywhere
    # one box covering the left column at depth 10 m
    boxes = [torch.tensor([[0.0, 0.0, 0.5, 1.0]])]
    loss = loss_fn(logits, boxes, [torch.tensor([10.])])
    p = 1 / 81
    per_class = -0.25 * (1 - p)**2 * math.log(p)
    pixel = (1 + 81 * 1e-6) * per_class  # one-hot + eps on every bin
    expected = (13 * 2 * pixel + 1 * 2 * pixel) / 4
    assert loss.item() == pytest.approx(expected, rel=1e-5)
    depth_map, fg = loss_fn.build_targets((1, 2, 2), boxes,
                                          [torch.tensor([10.])])
    assert fg.tolist() == [[[True, False], [True, False]]]
    assert depth_map[0, :, 0].tolist() == [10., 10.]
