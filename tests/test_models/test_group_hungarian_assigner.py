# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""RSH, depth predictor, losses and the group assigner against formulas
written from ../shared/spec/official_implementation.md."""
import math

import pytest
import torch
import torch.nn.functional as F
from mmdet3d.registry import MODELS, TASK_UTILS
from mmengine.structures import InstanceData

import projects.MonoDGP.monodgp  # noqa: F401
from projects.MonoDGP.monodgp.depth_bins import (lid_bin_indices,
                                                 lid_bin_values)
from projects.MonoDGP.monodgp.layers import (box6d_to_sampling_box,
                                             group_self_attn_mask,
                                             refine_reference)


def feats(shapes=((16, 32), (8, 16), (4, 8), (2, 4)), dim=256, bs=2):
    gen = torch.Generator().manual_seed(0)
    return [torch.randn(bs, dim, h, w, generator=gen) for h, w in shapes]


def test_rsh_shapes_probs_and_seg_mask():
    rsh = MODELS.build(dict(type='RegionSegmentationHead', seg_threshold=.5))
    inputs = feats()
    out = rsh(inputs)
    for feat, prob, seg, enhanced in zip(inputs, out['region_probs'],
                                         out['seg_masks'], out['mlvl_feats']):
        assert prob.shape == (2, 1) + feat.shape[-2:]
        assert prob.min() > 0 and prob.max() < 1
        assert torch.equal(seg, (prob > 0.5).float())
        assert torch.allclose(enhanced, feat * prob)
    no_seg = MODELS.build(
        dict(type='RegionSegmentationHead', seg_threshold=None))
    assert no_seg(inputs)['seg_masks'] is None


def test_rsh_rejects_odd_sizes():
    rsh = MODELS.build(dict(type='RegionSegmentationHead'))
    with pytest.raises(ValueError, match='half the size'):
        rsh(feats(((15, 32), (8, 16), (4, 8), (2, 4))))


def test_depth_predictor_shapes():
    predictor = MODELS.build(dict(type='MonoDGPDepthPredictor'))
    inputs = feats()
    mask = torch.zeros(2, 8, 16, dtype=torch.bool)
    out = predictor(inputs, mask, torch.randn(2, 256, 8, 16),
                    torch.ones(2, 1, 8, 16))
    assert out['depth_logits'].shape == (2, 81, 8, 16)
    assert out['weighted_depth'].shape == (2, 8, 16)
    assert out['depth_memory'].shape == (2, 128, 256)
    assert 0 < out['weighted_depth'].min() and \
        out['weighted_depth'].max() <= 60


def test_lid_bins():
    values = lid_bin_values(80, 1e-3, 60.)
    assert values.shape == (81, ) and values[-1] == 60.
    # just above each bin centre maps back to its own index; 0 (background)
    # and > 60 fall in the extra bin
    assert torch.equal(
        lid_bin_indices(values[:80] * 1.0001 + 1e-5, 80, 1e-3, 60.),
        torch.arange(80))
    assert lid_bin_indices(torch.tensor([0., 75.]), 80, 1e-3, 60.).tolist() \
        == [80, 80]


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


def test_laplacian_depth_loss_value():
    loss_fn = MODELS.build(dict(type='MonoDGPLaplacianDepthLoss'))
    pred = torch.tensor([[10., 0.5], [20., -0.2]], dtype=torch.float64)
    target = torch.tensor([12., 19.], dtype=torch.float64)
    # the official constant 1.4142, not sqrt(2) (1e-5 relative apart)
    expected = (1.4142 * math.exp(-0.5) * 2 + 0.5 +
                1.4142 * math.exp(0.2) * 1 - 0.2) / 4
    assert loss_fn(pred, target, avg_factor=4).item() == \
        pytest.approx(expected, rel=1e-12)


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


def test_box_aware_sampling_and_refinement():
    ref6 = torch.tensor([[[0.5, 0.4, 0.1, 0.3, 0.05, 0.15]]])
    assert torch.allclose(box6d_to_sampling_box(ref6),
                          torch.tensor([[[0.5, 0.4, 0.4, 0.2]]]))
    delta = torch.zeros(1, 1, 6)
    assert torch.allclose(refine_reference(delta, ref6), ref6, atol=1e-6)
    ref2 = torch.tensor([[[0.25, 0.75]]])
    out = refine_reference(delta, ref2)
    assert torch.allclose(out[..., :2], ref2, atol=1e-6)
    assert torch.allclose(out[..., 2:], torch.full((1, 1, 4), 0.5))


def test_group_attention_mask():
    mask = group_self_attn_mask(6, 3, torch.device('cpu'))
    assert mask.tolist()[0] == [False, False, False, True, True, True]
    assert mask.tolist()[4] == [True, True, True, False, False, False]
