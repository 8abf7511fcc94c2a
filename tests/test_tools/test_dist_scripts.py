# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""``tools/dist_train.sh`` and ``tools/dist_test.sh``: torchrun, the
arguments they pass on, and on a machine without CUDA two gloo processes
that train the demo config and test the checkpoint."""
import os
import os.path as osp
import subprocess
import sys

import pytest
import torch

from model_utils import KITTI_CONFIG, REPO, free_port, make_demo_set


@pytest.mark.parametrize('script,num_pos', [('dist_train.sh', 2),
                                            ('dist_test.sh', 3)])
def test_dist_scripts_use_torchrun(script, num_pos):
    text = open(osp.join(REPO, 'tools', script)).read()
    assert 'torchrun' in text and 'torch.distributed.launch' not in text
    assert '--launcher pytorch' in text
    for var in ('NNODES', 'NODE_RANK', 'PORT', 'MASTER_ADDR', 'PYTHONPATH'):
        assert var in text
    assert f'"${{@:{num_pos + 1}}}"' in text


def test_dist_train_script_reaches_train_py():
    # torchrun, the repo root on PYTHONPATH and the argument passing; the
    # --help of tools/train.py exits before any process group is made
    env = dict(os.environ, PORT=str(free_port()),
               PATH=osp.dirname(sys.executable) + os.pathsep +
               os.environ.get('PATH', ''))
    proc = subprocess.run(
        ['bash', osp.join(REPO, 'tools', 'dist_train.sh'), KITTI_CONFIG, '1',
         '--help'], env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert '--sync-bn' in proc.stdout


def _run_dist_script(script, args, work_dir):
    env = dict(os.environ, PORT=str(free_port()), OMP_NUM_THREADS='1',
               PATH=osp.dirname(sys.executable) + os.pathsep +
               os.environ.get('PATH', ''))
    proc = subprocess.run(
        ['bash', osp.join(REPO, 'tools', script), *args],
        env=env, capture_output=True, text=True, timeout=600, cwd=work_dir)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    return proc.stdout + proc.stderr


@pytest.mark.skipif(torch.cuda.is_available(), reason='the CPU (gloo) path')
def test_dist_train_and_test_scripts_run_on_cpu(tmp_path):
    # the real launchers on a machine without CUDA: 2 gloo processes train
    # the demo config for 2 iterations and test the checkpoint (KittiMetric
    # over both ranks' results)
    root = make_demo_set(tmp_path / 'demo_kitti', num_train=4, num_val=2)
    config = osp.join(REPO, 'projects/MonoDGP/configs/monodgp_demo.py')
    data = [
        f'train_dataloader.dataset.data_root={root}/',
        f'test_dataloader.dataset.data_root={root}/',
        f'test_evaluator.ann_file={root}/kitti_infos_val.pkl',
        'train_dataloader.num_workers=0', 'test_dataloader.num_workers=0',
        'train_dataloader.persistent_workers=False',
        'test_dataloader.persistent_workers=False'
    ]
    work_dir = tmp_path / 'work'
    log = _run_dist_script('dist_train.sh', [
        config, '2', '--work-dir', str(work_dir), '--cfg-options',
        'train_cfg.max_epochs=1', 'train_cfg.val_interval=2',
        'train_dataloader.batch_size=1', 'default_hooks.logger.interval=1',
        'val_dataloader=None',
        'val_cfg=None', 'val_evaluator=None', *data
    ], tmp_path)
    # mmengine's environment banner calls the world size "GPU number"
    assert 'Distributed training: True' in log and 'GPU number: 2' in log
    assert 'Epoch(train) [1][2/2]' in log
    ckpt = work_dir / 'epoch_1.pth'
    assert ckpt.is_file()
    log = _run_dist_script('dist_test.sh', [
        config, str(ckpt), '2', '--work-dir', str(work_dir / 'test'),
        '--cfg-options', *data
    ], tmp_path)
    assert 'Epoch(test) [1/1]' in log
    assert 'Car_3D_AP40_moderate_strict' in log
