# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""ONNX Runtime / OpenVINO sessions (``deployment/runtimes.py``): the graph
in the runtime gives the torch model's outputs.

A randomly initialised ResNet-18 MonoDGP at 384x128 (a multiple of the
preprocessor's 64), exported once (``exported`` of this folder's
``conftest.py``). The runtime tests need the optional packages of
``requirements/deploy.txt`` and skip without them.
"""
import warnings

import numpy as np
import pytest

from deployment_utils import INPUT_SHAPE, RUNTIMES
from projects.MonoDGP.monodgp.deployment import (OUTPUT_NAMES,
                                                 backend_available,
                                                 example_inputs, open_session,
                                                 torch_outputs)
from projects.MonoDGP.monodgp.deployment.runtimes import OPENVINO_PRECISIONS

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


@pytest.mark.skipif(not backend_available('openvino'),
                    reason='openvino is not installed')
@pytest.mark.parametrize('backend', ['openvino', 'openvino-bf16'])
def test_openvino_session_tells_the_precision_it_runs(exported, backend):
    """On a CPU without bfloat16 instructions OpenVINO runs 'openvino-bf16'
    in f32: the session reports what it runs and warns when that is not
    what the backend asks."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter('always')
        session = open_session(backend, exported['onnx'])
    asked = OPENVINO_PRECISIONS[backend]
    assert session.precision in ('f32', 'bf16')
    if backend == 'openvino':
        assert session.precision == 'f32'
    said = [str(w.message) for w in caught if backend in str(w.message)]
    assert len(said) == (session.precision != asked)
