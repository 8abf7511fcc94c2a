# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""ONNX export, ONNX Runtime / OpenVINO inference and the numpy decoding.

A randomly initialised ResNet-18 MonoDGP at 384x128 (a multiple of the
preprocessor's 64) is exported once per module. The runtime tests need the
optional packages of ``requirements/deploy.txt`` and skip without them;
the numpy decoding and the export checks run everywhere.
"""
import os.path as osp
import re

import numpy as np
import pytest
import torch
from mmdet3d.registry import MODELS

from model_utils import (KITTI_000007, REPO, model_cfg, run_tool_script,
                         set_scope)
from projects.MonoDGP.monodgp.apis import (cli, infer_and_save, init_model,
                                           init_runtime_model, load_cam2img)
from projects.MonoDGP.monodgp.deployment import (
    OUTPUT_NAMES, BackendUnavailableError, DecodeSettings, ExportShapeError,
    backend_available, decode_detections, example_inputs, export_onnx,
    open_session, torch_outputs)

CONFIG = osp.join(REPO, 'projects/MonoDGP/configs/monodgp_kitti.py')
FRAME = osp.join(KITTI_000007, 'training')
IMAGE = osp.join(FRAME, 'image_2/000007.png')
CALIB = osp.join(FRAME, 'calib/000007.txt')
INPUT_SHAPE = (128, 384)  # (h, w)
#: the test pipeline's MonoDGPAffineResize is its second step
OPTIONS = ['model.backbone.depth=18',
           'test_dataloader.dataset.pipeline.1.input_size=(384,128)']
#: tolerances of the issue: logits and boxes absolute, depth relative
LOGIT_BOX_ATOL = 1e-4
DEPTH_RTOL = 1e-3
RUNTIMES = [
    pytest.param(name, marks=pytest.mark.skipif(
        not backend_available(name), reason=f'{name} is not installed'))
    for name in ('onnxruntime', 'openvino')
]


def _options(*extra):
    from mmengine.config import DictAction
    return {k: DictAction._parse_iterable(v)
            for k, v in (o.split('=', 1) for o in [*OPTIONS, *extra])}


@pytest.fixture(scope='module')
def exported(tmp_path_factory):
    """A random model, its checkpoint and its graph."""
    pytest.importorskip('onnx')  # torch's exporter writes with it
    root = tmp_path_factory.mktemp('deploy')
    torch.manual_seed(0)
    model = init_model(CONFIG, None, cfg_options=_options())
    ckpt = str(root / 'r18.pth')
    torch.save({'state_dict': model.state_dict()}, ckpt)
    onnx_file = export_onnx(model, str(root / 'r18.onnx'), INPUT_SHAPE)
    return dict(model=model, ckpt=ckpt, onnx=onnx_file, root=root)


# ------------------------------------------------------ decoding, export
def test_numpy_decode_equals_the_head():
    """``decode_detections`` gives ``MonoDGPHead.predict_by_feat``'s
    detections for the same raw outputs (both mappings; the packed
    trans_mat of a random crop, shifted and scaled)."""
    from projects.MonoDGP.monodgp.datasets.transforms.affine_resize import \
        MonoDGPAffineResize
    set_scope()
    gen = torch.Generator().manual_seed(0)
    np.random.seed(1)
    resized = MonoDGPAffineResize(input_size=INPUT_SHAPE[::-1],
                                  random_crop=1.0)(
        dict(img=np.zeros((375, 1242, 3), np.uint8),
             cam2img=np.eye(4).tolist()))
    assert resized['trans_mat'][0, 2] != 0
    for mapping in ('image_size', 'trans_mat'):
        cfg = model_cfg().bbox_head
        cfg.bbox_coder.original_mapping = mapping
        head = MODELS.build(
            dict(cfg, train_cfg=None, test_cfg=dict(score_thr=0.8)))
        nq = 50
        outs = dict(
            cls_scores=torch.randn(1, 1, nq, 3, generator=gen),
            box6d=torch.rand(1, 1, nq, 6, generator=gen) * 0.3 + 0.1,
            size_3d=torch.rand(1, 1, nq, 3, generator=gen) * 3,
            heading=torch.randn(1, 1, nq, 24, generator=gen),
            depth=torch.rand(1, 1, nq, 2, generator=gen) * 40)
        cam2img = np.array(example_inputs(INPUT_SHAPE)['cam2img'][0])
        meta = dict(cam2img=cam2img.tolist(), ori_shape=(375, 1242),
                    img_shape=INPUT_SHAPE, trans_mat=resized['trans_mat'])
        res_3d, res_2d = (r[0] for r in head.predict_by_feat(outs, [meta]))
        dets = decode_detections(
            {k: v[0, 0].numpy() for k, v in outs.items()}, cam2img, meta,
            DecodeSettings(score_thr=0.8,
                           original_mapping=mapping))
        assert 0 < len(dets['labels']) < 50
        np.testing.assert_array_equal(dets['labels'], res_3d.labels_3d)
        np.testing.assert_allclose(dets['scores'], res_3d.scores_3d,
                                   rtol=1e-5)
        np.testing.assert_allclose(
            dets['bboxes_3d'], res_3d.bboxes_3d.tensor, rtol=1e-5,
            atol=1e-4)
        np.testing.assert_allclose(dets['bboxes'], res_2d.bboxes, rtol=1e-5,
                                   atol=1e-3)
        np.testing.assert_allclose(dets['alphas'], res_3d.alphas, atol=1e-5)


def test_export_refuses_a_padded_size(tmp_path):
    model = init_model(CONFIG, None, cfg_options=_options())
    with pytest.raises(ExportShapeError, match='pad_size_divisor'):
        export_onnx(model, str(tmp_path / 'x.onnx'), (96, 320))


def test_graph_has_standard_ops_only(exported):
    onnx = pytest.importorskip('onnx')
    graph = onnx.load(exported['onnx']).graph
    ops = {node.op_type for node in graph.node}
    domains = {node.domain for node in graph.node}
    assert 'GridSample' in ops  # deformable attention
    assert domains <= {'', 'ai.onnx'}  # no custom op
    assert [o.name for o in graph.output] == list(OUTPUT_NAMES)


def test_missing_packages_are_named(monkeypatch, tmp_path):
    from projects.MonoDGP.monodgp.deployment import optional, runtimes
    model = init_model(CONFIG, None, cfg_options=_options())
    for module in (optional, runtimes):
        monkeypatch.setattr(module, 'package_available', lambda name: False)
    with pytest.raises(BackendUnavailableError, match='deploy.txt'):
        open_session('onnxruntime', str(tmp_path / 'x.onnx'))
    with pytest.raises(BackendUnavailableError, match='onnx package'):
        export_onnx(model, str(tmp_path / 'x.onnx'), INPUT_SHAPE)


# ---------------------------------------------------------- runtimes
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


def _infer(model, out):
    """What ``tools/infer.py`` runs: the real KITTI frame, threshold 0."""
    return infer_and_save(model, IMAGE, load_cam2img(CALIB), str(out), CALIB)


@pytest.mark.parametrize('backend', RUNTIMES)
def test_infer_backend_equals_torch(exported, backend, tmp_path):
    """``tools/infer.py --backend``'s model on the real KITTI frame: the
    same detections, in the same order, as the torch model."""
    _check_backend_equals_torch(exported, backend, tmp_path)


@pytest.mark.skipif(not backend_available('onnxruntime'),
                    reason='onnxruntime is not installed')
def test_infer_backend_decodes_through_trans_mat(exported, tmp_path):
    """With ``original_mapping='trans_mat'`` the same graph (the mapping is
    outside it) gives the torch model's detections: the runtime's
    geometric-depth scale and box decoding come from the packed
    ``trans_mat`` as the torch head's."""
    _check_backend_equals_torch(
        exported, 'onnxruntime', tmp_path,
        extra=('model.bbox_head.bbox_coder.original_mapping=trans_mat', ))


def _check_backend_equals_torch(exported, backend, tmp_path, extra=()):
    options = _options(*extra)
    ref = _infer(init_model(CONFIG, exported['ckpt'], 'cpu', options, 0.0),
                 tmp_path / 'torch')
    got = _infer(
        init_runtime_model(CONFIG, exported['onnx'], backend, options, 0.0),
        tmp_path / backend)
    ref_3d, got_3d = (r['sample'].pred_instances_3d for r in (ref, got))
    assert len(got_3d) == len(ref_3d) == 50  # threshold 0: the top-k
    torch.testing.assert_close(got_3d.labels_3d, ref_3d.labels_3d)
    torch.testing.assert_close(got_3d.scores_3d, ref_3d.scores_3d,
                               rtol=1e-3, atol=1e-5)
    torch.testing.assert_close(got_3d.bboxes_3d.tensor,
                               ref_3d.bboxes_3d.tensor, rtol=1e-3,
                               atol=1e-3)
    torch.testing.assert_close(got['sample'].pred_instances.bboxes,
                               ref['sample'].pred_instances.bboxes,
                               rtol=1e-4, atol=1e-2)
    # the written lines: same classes, values equal to their 2 decimals
    assert len(got['lines']) == len(ref['lines'])
    for mine, theirs in zip(got['lines'], ref['lines']):
        a, b = mine.split(), theirs.split()
        assert a[0] == b[0]
        np.testing.assert_allclose(
            np.float64(a[1:]), np.float64(b[1:]), rtol=1e-3, atol=0.011)
    # the tool runs that model: it writes the same file
    proc = run_tool_script(
        'infer.py', IMAGE, '--calib', CALIB, '--config', CONFIG, '--out-dir',
        tmp_path / 'tool', '--checkpoint', exported['onnx'], '--backend',
        backend, '--score-thr', '0', '--cfg-options', *OPTIONS, *extra)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert (tmp_path / 'tool' / '000007.txt').read_text() == \
        (tmp_path / backend / '000007.txt').read_text()


@pytest.mark.parametrize('backend', RUNTIMES)
def test_infer_tool_refuses_another_input_size(exported, backend, tmp_path):
    proc = run_tool_script(
        'infer.py', IMAGE, '--calib', CALIB, '--config', CONFIG, '--out-dir',
        tmp_path, '--checkpoint', exported['onnx'], '--backend', backend,
        '--cfg-options', OPTIONS[0])
    assert proc.returncode == cli.EXIT_BAD_INPUT
    assert 'export with --shape 384 1280' in proc.stderr


def test_export_tool_verify(exported, tmp_path):
    pytest.importorskip('onnxruntime')
    proc = run_tool_script('deployment/export_onnx.py', CONFIG,
                           exported['ckpt'], tmp_path / 'm.onnx', '--verify',
                           '--cfg-options', *OPTIONS)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert f'(input {INPUT_SHAPE[0]}x{INPUT_SHAPE[1]},' in proc.stdout
    diffs = re.findall(r'max \|onnxruntime - torch\| = (\S+)$', proc.stdout,
                       re.M)
    assert diffs and max(map(float, diffs)) < 1e-3
