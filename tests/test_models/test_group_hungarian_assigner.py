# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""MonoDGPGroupHungarianAssigner (``group_hungarian_assigner.py``): each
ground truth matched once per query group, each group on its own block."""
import pytest
import torch
from mmdet3d.registry import TASK_UTILS
from mmengine.structures import InstanceData

import projects.MonoDGP.monodgp  # noqa: F401


def assigner():
    return TASK_UTILS.build(
        dict(
            type='MonoDGPGroupHungarianAssigner',
            match_costs=[
                dict(type='mmdet.FocalLossCost', weight=2.0),
                dict(type='MonoDGPBoxSidesL1Cost', weight=5.0),
                dict(type='mmdet.IoUCost', iou_mode='giou', weight=2.0),
                dict(type='MonoDGPCenter3DL1Cost', weight=10.0)
            ]))


def instances(num, gen):
    box6d = torch.rand(num, 6, generator=gen) * 0.2 + 0.1
    cx, cy, left, right, top, bottom = box6d.unbind(-1)
    return InstanceData(
        labels=torch.randint(0, 3, (num, ), generator=gen),
        scores=torch.randn(num, 3, generator=gen),
        bboxes=torch.stack([cx - left, cy - top, cx + right, cy + bottom],
                           -1),
        centers=box6d[:, :2],
        sides=box6d[:, 2:])


@pytest.mark.parametrize('num_groups', [11, 1])
def test_group_assigner_matches_each_gt_once_per_group(num_groups):
    gen = torch.Generator().manual_seed(0)
    preds, gts = instances(50 * num_groups, gen), instances(4, gen)
    result = assigner().assign(preds, gts, num_groups=num_groups)
    gt_inds = result.gt_inds.view(num_groups, 50)
    for group in gt_inds:
        assert sorted(group[group > 0].tolist()) == [1, 2, 3, 4]
    assert (result.gt_inds > 0).sum() == 4 * num_groups
    # each group is matched on its own block: same as matching it alone
    block = assigner().assign(preds[50:100], gts, num_groups=1) \
        if num_groups > 1 else result
    if num_groups > 1:
        assert torch.equal(block.gt_inds, gt_inds[1])


def test_group_assigner_empty_gt():
    gen = torch.Generator().manual_seed(0)
    preds = instances(550, gen)
    gts = instances(0, gen)
    result = assigner().assign(preds, gts, num_groups=11)
    assert (result.gt_inds == 0).all()
