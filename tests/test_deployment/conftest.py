# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Fixtures of the deployment tests: a random model, its checkpoint and its
ONNX graph, exported once."""
import pytest
import torch

from deployment_utils import CONFIG, INPUT_SHAPE, model_options
from projects.MonoDGP.monodgp.apis import init_model
from projects.MonoDGP.monodgp.deployment import export_onnx


@pytest.fixture(scope='session')
def exported(tmp_path_factory):
    """A random model, its checkpoint and its graph."""
    pytest.importorskip('onnx')  # torch's exporter writes with it
    root = tmp_path_factory.mktemp('deploy')
    torch.manual_seed(0)
    model = init_model(CONFIG, None, cfg_options=model_options())
    ckpt = str(root / 'r18.pth')
    torch.save({'state_dict': model.state_dict()}, ckpt)
    onnx_file = export_onnx(model, str(root / 'r18.onnx'), INPUT_SHAPE)
    return dict(model=model, ckpt=ckpt, onnx=onnx_file, root=root)
