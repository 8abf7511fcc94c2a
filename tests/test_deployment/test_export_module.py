# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""ONNX export (``deployment/export_module.py``): the sizes it refuses, a
graph of standard ops only.

A randomly initialised ResNet-18 MonoDGP at 384x128 (a multiple of the
preprocessor's 64), exported once (``exported`` of this folder's
``conftest.py``).
"""
import pytest

from deployment_utils import CONFIG, model_options
from projects.MonoDGP.monodgp.apis import init_model
from projects.MonoDGP.monodgp.deployment import (OUTPUT_NAMES,
                                                 ExportShapeError, export_onnx)


def test_export_refuses_a_padded_size(tmp_path):
    model = init_model(CONFIG, None, cfg_options=model_options())
    with pytest.raises(ExportShapeError, match='pad_size_divisor'):
        export_onnx(model, str(tmp_path / 'x.onnx'), (96, 320))


def test_graph_has_standard_ops_only(exported):
    onnx = pytest.importorskip('onnx')
    graph = onnx.load(exported['onnx']).graph
    ops = [node.op_type for node in graph.node]
    domains = {node.domain for node in graph.node}
    # one GridSample per level of every deformable attention (mmcv's
    # grid_sample sampler)
    attentions = [m for m in exported['model'].modules()
                  if hasattr(m, 'cpu_sampler')]
    assert len(attentions) > 0
    assert ops.count('GridSample') == sum(m.num_levels for m in attentions)
    assert domains <= {'', 'ai.onnx'}  # no custom op
    assert [o.name for o in graph.output] == list(OUTPUT_NAMES)
