# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Fold every convolution's batch norm into it before testing.

In eval mode a batch norm is a fixed per-channel affine map, so mmcv's
``fuse_conv_bn`` can fold it into the convolution before it: the same
outputs up to float rounding, one memory pass less per layer (``tools/test.py
--fuse-conv-bn``, as mmdet 2.x's test tool had it). Only for testing: the
folded model has no batch norms left to train.
"""
from mmcv.cnn import fuse_conv_bn
from mmengine.hooks import Hook
from mmengine.model import is_model_wrapper

from mmdet3d.registry import HOOKS

__all__ = ['MonoDGPFuseConvBNHook']


@HOOKS.register_module()
class MonoDGPFuseConvBNHook(Hook):
    """Fold conv + batch-norm pairs of the model when testing starts (after
    the checkpoint is loaded)."""

    priority = 'VERY_LOW'

    def before_test(self, runner) -> None:
        model = runner.model
        if is_model_wrapper(model):
            model = model.module
        fuse_conv_bn(model)
