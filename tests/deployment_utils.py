# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Shared helpers of the deployment tests (``tests/test_deployment``): the
config and options of the small exported model, the runtimes to test."""
import os.path as osp

import pytest

from model_utils import REPO
from projects.MonoDGP.monodgp.deployment import backend_available

CONFIG = osp.join(REPO, 'projects/MonoDGP/configs/monodgp_kitti.py')
INPUT_SHAPE = (128, 384)  # (h, w)
#: the test pipeline's MonoDGPAffineResize is its second step
OPTIONS = ['model.backbone.depth=18',
           'test_dataloader.dataset.pipeline.1.input_size=(384,128)']
RUNTIMES = [
    pytest.param(name, marks=pytest.mark.skipif(
        not backend_available(name), reason=f'{name} is not installed'))
    for name in ('onnxruntime', 'openvino')
]


def model_options(*extra):
    """``OPTIONS`` and ``extra`` (``key=value``) as ``cfg_options``."""
    from mmengine.config import DictAction
    return {k: DictAction._parse_iterable(v)
            for k, v in (o.split('=', 1) for o in [*OPTIONS, *extra])}
