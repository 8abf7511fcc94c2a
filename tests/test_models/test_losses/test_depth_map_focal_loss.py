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


def _painted_by_slicing(shape, bboxes, depths):
    """The target map as the official code paints it: box by box, far to
    near, with tensor slicing (a negative corner counts from the end)."""
    _, height, width = shape
    depth_map = torch.zeros(shape)
    fg_mask = torch.zeros(shape, dtype=torch.bool)
    for i, (boxes, depth) in enumerate(zip(bboxes, depths)):
        boxes = boxes * boxes.new_tensor([width, height, width, height])
        corners = torch.cat([boxes[:, :2].floor(), boxes[:, 2:].ceil()], 1)
        order = torch.argsort(depth, descending=True)
        for box, value in zip(corners.long()[order], depth[order]):
            x1, y1, x2, y2 = box.tolist()
            depth_map[i, y1:y2, x1:x2] = value
            fg_mask[i, y1:y2, x1:x2] = True
    return depth_map, fg_mask


def test_targets_equal_box_by_box_painting():
    """The targets are built without reading a box on the host; they equal
    the painting loop on boxes inside, across and outside the map (also
    left of it: slicing wraps negative corners), empty images, overlaps
    and equal depths."""
    loss_fn = MODELS.build(dict(type='MonoDGPDepthMapFocalLoss'))
    gen = torch.Generator().manual_seed(0)
    shape = (3, 24, 80)
    for _ in range(100):
        bboxes, depths = [], []
        for _ in range(shape[0]):
            num = int(torch.randint(0, 8, (1, ), generator=gen))
            corner = torch.rand(num, 2, generator=gen) * 1.4 - 0.2
            size = torch.rand(num, 2, generator=gen) * 0.6 - 0.1
            bboxes.append(torch.cat([corner, corner + size], 1))
            depths.append(
                torch.randint(1, 6, (num, ), generator=gen).float() * 7.5)
        want_map, want_mask = _painted_by_slicing(shape, bboxes, depths)
        got_map, got_mask = loss_fn.build_targets(shape, bboxes, depths)
        assert torch.equal(got_mask, want_mask)
        assert torch.equal(got_map, want_map)
