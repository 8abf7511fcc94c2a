# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""MonoDGPDepthPredictor (``depth_predictor.py``): output shapes and the
weighted depth range."""
import torch
from mmdet3d.registry import MODELS

from model_utils import feats
import projects.MonoDGP.monodgp  # noqa: F401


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
