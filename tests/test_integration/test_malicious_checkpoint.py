# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""A checkpoint whose pickle runs code runs nothing, through every tool
that reads a checkpoint and through mmdet3d's own loaders.

The payload would create a marker file when unpickled; every entry point
must refuse the file (the tools: one line naming the file and the refused
type, exit status 2) and leave no marker.
"""
import os.path as osp

import pytest
import torch
from mmdet3d.apis import MonoDet3DInferencer, init_model
from mmengine.utils import digit_version

from checkpoint_utils import write_malicious
from model_utils import (DEMO_CONFIG, KITTI_000007, make_demo_set,
                         run_tool_script, stderr_lines)

KITTI_FRAME = osp.join(KITTI_000007, 'training')


@pytest.fixture(scope='module')
def demo_root(tmp_path_factory):
    return make_demo_set(tmp_path_factory.mktemp('evil') / 'demo', 2, 1)


@pytest.fixture
def bad(tmp_path):
    """(malicious checkpoint, marker it would create)."""
    marker = tmp_path / 'pwned'
    return write_malicious(tmp_path / 'bad.pth', marker), marker


def _data_options(root):
    return [
        f'train_dataloader.dataset.data_root={root}/',
        f'val_dataloader.dataset.data_root={root}/',
        f'test_dataloader.dataset.data_root={root}/',
        f'val_evaluator.ann_file={root}/kitti_infos_val.pkl',
        f'test_evaluator.ann_file={root}/kitti_infos_val.pkl',
        'train_dataloader.num_workers=0',
        'train_dataloader.persistent_workers=False',
        'val_dataloader.num_workers=0',
        'val_dataloader.persistent_workers=False',
        'test_dataloader.num_workers=0',
        'test_dataloader.persistent_workers=False', 'train_cfg.max_epochs=1'
    ]


def _refused(proc, path, marker):
    err = stderr_lines(proc.stderr)
    assert proc.returncode == 2, proc.stderr[-3000:]
    assert len(err) == 1 and path in err[0] and 'open' in err[0], err
    assert '--trust-checkpoint' in err[0]
    assert not marker.exists()


def test_test_tool(tmp_path, bad, demo_root):
    path, marker = bad
    proc = run_tool_script('test.py', DEMO_CONFIG, path, '--work-dir',
                           tmp_path / 'w', '--cfg-options',
                           *_data_options(demo_root))
    _refused(proc, path, marker)


def test_train_tool_load_from(tmp_path, bad, demo_root):
    path, marker = bad
    proc = run_tool_script('train.py', DEMO_CONFIG, '--work-dir',
                           tmp_path / 'w', '--cfg-options',
                           f'load_from={path}', *_data_options(demo_root))
    _refused(proc, path, marker)


def test_train_tool_resume(tmp_path, bad, demo_root):
    path, marker = bad
    proc = run_tool_script('train.py', DEMO_CONFIG, '--work-dir',
                           tmp_path / 'w', '--resume', path, '--cfg-options',
                           *_data_options(demo_root))
    _refused(proc, path, marker)


def test_infer_tool(tmp_path, bad):
    path, marker = bad
    proc = run_tool_script(
        'infer.py', osp.join(KITTI_FRAME, 'image_2', '000007.png'),
        '--calib', osp.join(KITTI_FRAME, 'calib', '000007.txt'), '--config',
        DEMO_CONFIG, '--checkpoint', path, '--out-dir', tmp_path / 'o')
    _refused(proc, path, marker)


def test_official_converter(tmp_path, bad):
    path, marker = bad
    proc = run_tool_script('model_converters/convert_official_checkpoint.py',
                           path, tmp_path / 'out.pth')
    _refused(proc, path, marker)
    assert not (tmp_path / 'out.pth').exists()


@pytest.mark.skipif(
    digit_version(torch.__version__) < digit_version('2.6.0'),
    reason="mmengine's loader is torch's full pickle before torch 2.6 (the "
    'plugin leaves it alone; README, Safety)')
def test_mmdet3d_loaders_stay_weights_only(bad):
    """mmdet3d's own APIs go through mmengine's loader, which the plugin
    leaves as it is (torch's weights-only default refuses the payload)."""
    path, marker = bad
    with pytest.raises(Exception, match='[Ww]eights only load failed'):
        init_model(DEMO_CONFIG, path, device='cpu')
    with pytest.raises(Exception, match='[Ww]eights only load failed'):
        MonoDet3DInferencer(model=DEMO_CONFIG, weights=path, device='cpu')
    assert not marker.exists()
