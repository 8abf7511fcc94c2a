# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""RegionSegmentationHead (``region_seg_head.py``): shapes, region
probabilities and the segmentation mask."""
import pytest
import torch
from mmdet3d.registry import MODELS

from model_utils import feats
import projects.MonoDGP.monodgp  # noqa: F401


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
