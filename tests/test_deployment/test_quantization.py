# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""INT8 quantization of the exported graph (``deployment/quantization.py``,
``tools/deployment/quantize_onnx.py``): calibration images of the training
split, the backbone's convolutions in int8, a graph both runtimes run with
outputs near the float graph's, and the errors a wrong module or sample
count gets.

The graph is ``exported`` of this folder's ``conftest.py`` (a random
ResNet-18 MonoDGP at 384x128); the calibration images are a tiny rendered
demo set. Needs the optional packages of ``requirements/deploy.txt``.
"""
import numpy as np
import pytest

from deployment_utils import CONFIG, INPUT_SHAPE, OPTIONS, RUNTIMES
from deployment_utils import model_options
from model_utils import make_demo_set, run_tool_script
from projects.MonoDGP.monodgp.apis import load_config
from projects.MonoDGP.monodgp.deployment import open_session
from projects.MonoDGP.monodgp.deployment.quantization import (
    calibration_inputs, quantized_nodes)
from projects.MonoDGP.monodgp.errors import InputError

onnx = pytest.importorskip('onnx')
pytest.importorskip('onnxruntime')

NUM_TRAIN = 3


@pytest.fixture(scope='module')
def demo_cfg(tmp_path_factory):
    """The deployment tests' config on a rendered set of 3 training
    frames and 1 validation frame."""
    root = tmp_path_factory.mktemp('calib') / 'demo'
    make_demo_set(root, num_train=NUM_TRAIN, num_val=1)
    return load_config(CONFIG, model_options(
        *(f'{split}_dataloader.dataset.data_root={root}/'
          for split in ('train', 'val', 'test'))))


def test_calibration_inputs_are_graph_inputs_of_the_training_split(
        demo_cfg):
    feeds = calibration_inputs(demo_cfg, INPUT_SHAPE, 2)
    assert len(feeds) == 2
    h, w = INPUT_SHAPE
    for feed in feeds:
        assert feed['img'].shape == (1, 3, h, w)
        assert feed['img'].dtype == np.float32
        assert feed['cam2img'].shape == (1, 4, 4)
        assert feed['original_height'].shape == (1, )
    # evenly spaced over the split: its first and last frame differ
    assert not np.array_equal(feeds[0]['img'], feeds[1]['img'])
    # more than the split holds: each frame once
    assert len(calibration_inputs(demo_cfg, INPUT_SHAPE, 10)) == NUM_TRAIN
    val = calibration_inputs(demo_cfg, INPUT_SHAPE, 10, split='val')
    assert len(val) == 1
    with pytest.raises(InputError, match='positive'):
        calibration_inputs(demo_cfg, INPUT_SHAPE, 0)


def test_quantized_nodes_are_the_modules_convolutions(exported):
    backbone = quantized_nodes(exported['onnx'], ['Conv'], ['backbone'])
    # ResNet-18: the stem, 16 block convolutions, 3 downsamples
    assert len(backbone) == 20
    assert all(name.startswith('/backbone/') for name in backbone)
    everything = quantized_nodes(exported['onnx'], ['Conv'])
    assert set(backbone) < set(everything)
    assert any(n.startswith('/depth_predictor/') for n in everything)
    with pytest.raises(InputError, match='its modules: backbone'):
        quantized_nodes(exported['onnx'], ['Conv'], ['no_such_module'])


@pytest.fixture(scope='module')
def quantized(exported, demo_cfg, tmp_path_factory):
    """The tool's INT8 graph of the exported one (backbone convolutions,
    calibrated on the 3 training frames), and the validation frame's
    input."""
    cfg_file = tmp_path_factory.mktemp('quant') / 'cfg.py'
    demo_cfg.dump(str(cfg_file))
    out = cfg_file.parent / 'int8.onnx'
    proc = run_tool_script('deployment/quantize_onnx.py', cfg_file,
                           exported['onnx'], out, '--calib-samples', '8')
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert ('quantized 20 Conv node(s) of backbone with 3 calibration '
            'image(s) of the train split') in proc.stdout
    # a frame it was not calibrated on
    return dict(path=str(out),
                feed=calibration_inputs(demo_cfg, INPUT_SHAPE, 1, 'val')[0])


def test_quantized_graph_has_int8_backbone_weights(exported, quantized):
    graph = onnx.load(quantized['path']).graph
    convs = {n.name: n for n in graph.node if n.op_type == 'Conv'}
    producers = {o: n for n in graph.node for o in n.output}
    int8 = {i.name for i in graph.initializer
            if i.data_type == onnx.TensorProto.INT8}
    for name, conv in convs.items():
        weight = producers.get(conv.input[1])
        dequantized = weight is not None and \
            weight.op_type == 'DequantizeLinear' and weight.input[0] in int8
        # the backbone's weights are int8, every other convolution's float
        assert dequantized == name.startswith('/backbone/'), name


@pytest.mark.parametrize('backend', RUNTIMES)
def test_quantized_graph_runs_near_the_float_graph(exported, quantized,
                                                   backend):
    feed = quantized['feed']
    ref = open_session('onnxruntime', exported['onnx']).run(feed)
    got = open_session(backend, quantized['path']).run(feed)
    for name, value in got.items():
        assert value.shape == ref[name].shape
        assert np.isfinite(value).all(), name
    # int8 rounding moves the outputs, a little: the quantized graph is
    # not the float one, and every output follows the float one's
    assert not np.array_equal(got['cls_scores'], ref['cls_scores'])
    for name, value in got.items():
        corr = np.corrcoef(value.ravel(), ref[name].ravel())[0, 1]
        assert corr > 0.99, (name, corr)


def test_quantize_tool_refuses_a_missing_graph(tmp_path):
    proc = run_tool_script('deployment/quantize_onnx.py', CONFIG,
                           tmp_path / 'missing.onnx', tmp_path / 'out.onnx',
                           '--cfg-options', *OPTIONS)
    assert proc.returncode == 2
    assert 'missing.onnx' in proc.stderr and 'does not exist' in proc.stderr
