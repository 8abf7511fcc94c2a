# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""ONNX Runtime / OpenVINO sessions (``deployment/runtimes.py``): the graph
in the runtime gives the torch model's outputs.

A randomly initialised ResNet-18 MonoDGP at 384x128 (a multiple of the
preprocessor's 64), exported once (``exported`` of this folder's
``conftest.py``). The runtime tests need the optional packages of
``requirements/deploy.txt`` and skip without them.
"""
import numpy as np
import pytest

from deployment_utils import INPUT_SHAPE, RUNTIMES
from projects.MonoDGP.monodgp.deployment import (OUTPUT_NAMES, example_inputs,
                                                 open_session, torch_outputs)

#: tolerances of the issue: logits and boxes absolute, depth relative
LOGIT_BOX_ATOL = 1e-4
DEPTH_RTOL = 1e-3


@pytest.mark.parametrize('backend', RUNTIMES)
def test_runtime_equals_torch(exported, backend):
    """The graph in the runtime (deformable attention as GridSample) gives
    the torch model's outputs (its sparse sampler) on the same input."""
    inputs = example_inputs(INPUT_SHAPE, seed=3)
    expected = torch_outputs(exported['model'], inputs, INPUT_SHAPE)
    got = open_session(backend, exported['onnx']).run(
        {k: v.numpy() for k, v in inputs.items()})
    for name in OUTPUT_NAMES:
        assert got[name].shape == expected[name].shape, name
    for name in ('cls_scores', 'box6d', 'size_3d', 'heading'):
        np.testing.assert_allclose(got[name], expected[name], rtol=0,
                                   atol=LOGIT_BOX_ATOL, err_msg=name)
    np.testing.assert_allclose(got['depth'][..., 0],
                               expected['depth'][..., 0], rtol=DEPTH_RTOL,
                               atol=0, err_msg='depth')
    np.testing.assert_allclose(got['depth'][..., 1],
                               expected['depth'][..., 1], rtol=0,
                               atol=LOGIT_BOX_ATOL, err_msg='log sigma')
