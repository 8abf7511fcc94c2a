# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""``tools/test.py --backend``: the exported graph through the config's
test loop writes the torch model's KITTI result lines, and evaluates with
the config's metric.

The graph is ``exported`` of this folder's ``conftest.py`` (a random
ResNet-18 MonoDGP at 384x128); the frames are a tiny rendered demo set.
Needs the optional packages of ``requirements/deploy.txt``.
"""
import numpy as np
import pytest

from deployment_utils import CONFIG, OPTIONS, RUNTIMES
from model_utils import make_demo_set, run_tool_script
from projects.MonoDGP.monodgp.apis import cli

NUM_TEST = 2


@pytest.fixture(scope='module')
def demo_root(tmp_path_factory):
    root = tmp_path_factory.mktemp('test_backend') / 'demo'
    make_demo_set(root, num_train=1, num_val=2, num_test=NUM_TEST)
    return root


def _test_tool(checkpoint, work, *args, split='val', root=None):
    """``tools/test.py`` on ``split`` of the demo set, every query kept."""
    data = [] if root is None else [
        f'test_dataloader.dataset.data_root={root}/',
        f'test_dataloader.dataset.ann_file=kitti_infos_{split}.pkl',
        'test_dataloader.dataset.data_prefix.img='
        f'{"testing" if split == "test" else "training"}/image_2',
        f'test_evaluator.ann_file={root}/kitti_infos_{split}.pkl'
    ]
    return run_tool_script(
        'test.py', CONFIG, checkpoint, '--work-dir', work, *args,
        '--cfg-options', *OPTIONS, *data, 'model.test_cfg.score_thr=0.0',
        'test_dataloader.num_workers=0',
        'test_dataloader.persistent_workers=False')


def test_backend_writes_the_torch_models_results(exported, demo_root,
                                                 tmp_path):
    runs = {}
    for name, checkpoint, args in (
            ('torch', exported['ckpt'], ()),
            ('onnxruntime', exported['onnx'], ('--backend', 'onnxruntime'))):
        pytest.importorskip(name)
        out = tmp_path / name
        proc = _test_tool(checkpoint, tmp_path / f'work_{name}',
                          '--format-only', '--submission-dir', out, *args,
                          split='test', root=demo_root)
        assert proc.returncode == 0, proc.stderr[-3000:]
        runs[name] = {p.name: p.read_text().splitlines()
                      for p in (out / 'pred_instances_3d').iterdir()}
    ref, got = runs['torch'], runs['onnxruntime']
    assert sorted(got) == [f'{i:06d}.txt' for i in range(NUM_TEST)]
    for name, lines in ref.items():
        assert len(lines) == len(got[name]) == 50  # threshold 0: the top-k
        for mine, theirs in zip(got[name], lines):
            a, b = mine.split(), theirs.split()
            assert a[0] == b[0]
            np.testing.assert_allclose(
                np.float64(a[1:]), np.float64(b[1:]), rtol=1e-3, atol=0.011)


@pytest.mark.parametrize('backend', RUNTIMES[-1:])
def test_backend_evaluates_with_the_configs_metric(exported, demo_root,
                                                   backend, tmp_path):
    proc = _test_tool(exported['onnx'], tmp_path / 'work', '--backend',
                      backend, root=demo_root)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert 'Car_3D_AP40_moderate_strict' in proc.stdout + proc.stderr
    assert f'These metrics are of the exported graph {exported["onnx"]} ' \
        f'in {backend}.' in proc.stdout


def test_backend_refuses_fuse_conv_bn(exported, tmp_path):
    proc = _test_tool(exported['onnx'], tmp_path / 'work', '--backend',
                      'onnxruntime', '--fuse-conv-bn')
    assert proc.returncode == cli.EXIT_BAD_INPUT
    assert '--fuse-conv-bn is for --backend torch' in proc.stderr
