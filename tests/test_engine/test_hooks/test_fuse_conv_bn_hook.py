# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""``MonoDGPFuseConvBNHook`` (``tools/test.py --fuse-conv-bn``) folds the
batch norms into the convolutions when testing starts: none is left in the
backbone, and the outputs stay those of the unfolded model."""
import copy
from types import SimpleNamespace

import torch
from mmdet3d.registry import HOOKS
from torch import nn

from model_utils import make_batch, small_model

HEAD_KEYS = ('cls_scores', 'box6d', 'size_3d', 'heading', 'depth')


def test_hook_folds_batch_norms_with_the_same_outputs():
    model = small_model()
    for module in model.backbone.modules():  # a non-trivial affine map
        if isinstance(module, nn.BatchNorm2d):
            module.running_mean.uniform_(-0.5, 0.5)
            module.running_var.uniform_(0.5, 2.0)
    model.eval()
    folded = copy.deepcopy(model)
    HOOKS.build(dict(type='MonoDGPFuseConvBNHook')).before_test(
        SimpleNamespace(model=folded))
    assert not any(
        isinstance(m, nn.BatchNorm2d) for m in folded.backbone.modules())
    assert any(isinstance(m, nn.BatchNorm2d) for m in model.backbone.modules())
    inputs, samples = make_batch((0, ))
    with torch.no_grad():
        expected = model._forward(inputs, samples)
        got = folded._forward(inputs, samples)
    for key in HEAD_KEYS:
        torch.testing.assert_close(got[key], expected[key], rtol=1e-4,
                                   atol=1e-4)
