# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""The runtime model of ``tools/infer.py --backend``
(``deployment/runtime_detector.py``): the torch model's detections on the
real KITTI frame, the same lines from the tool, and the input size it
refuses.

A randomly initialised ResNet-18 MonoDGP at 384x128 (a multiple of the
preprocessor's 64), exported once (``exported`` of this folder's
``conftest.py``). The runtime tests need the optional packages of
``requirements/deploy.txt`` and skip without them.
"""
import os.path as osp

import numpy as np
import pytest
import torch

from deployment_utils import CONFIG, OPTIONS, RUNTIMES, model_options
from model_utils import KITTI_000007, run_tool_script
from projects.MonoDGP.monodgp.apis import (cli, infer_and_save, init_model,
                                           init_runtime_model, load_cam2img)
from projects.MonoDGP.monodgp.deployment import backend_available

FRAME = osp.join(KITTI_000007, 'training')
IMAGE = osp.join(FRAME, 'image_2/000007.png')
CALIB = osp.join(FRAME, 'calib/000007.txt')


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
    options = model_options(*extra)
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
