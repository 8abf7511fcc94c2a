# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""tools/test.py, run as its command line does: --format-only writes one
KITTI txt per test frame, named by the frame ids of the infos; --show-dir
writes one picture per frame."""
import os.path as osp

import torch
from mmdet3d.registry import MODELS
from mmengine.config import Config

from model_utils import REPO, make_demo_set, run_tool_script, set_scope

CONFIG = osp.join(REPO, 'projects/MonoDGP/configs/monodgp_kitti.py')
NUM_TEST = 3
#: a small model and input keep the test fast
SMALL = ['model.backbone.depth=18', 'model.backbone.init_cfg=None',
         'test_dataloader.dataset.pipeline.1.input_size=(256,64)']


def demo_root_and_checkpoint(tmp_path, num_val, num_test):
    """A tiny demo set and a randomly initialised checkpoint."""
    root = tmp_path / 'demo'
    make_demo_set(root, num_train=1, num_val=num_val, num_test=num_test)
    set_scope()
    cfg = Config.fromfile(CONFIG)
    cfg.model.backbone.update(depth=18, init_cfg=None)
    ckpt = str(tmp_path / 'random.pth')
    # one fixed random model whatever ran before in this process: which
    # frames get a picture depends on its boxes
    torch.manual_seed(0)
    torch.save({'state_dict': MODELS.build(cfg.model).state_dict()}, ckpt)
    return root, ckpt


def test_format_only_writes_every_test_frame(tmp_path):
    root, ckpt = demo_root_and_checkpoint(tmp_path, 1, NUM_TEST)
    out = tmp_path / 'submission'
    proc = run_tool_script(
        'test.py', CONFIG, ckpt, '--work-dir', tmp_path / 'work',
        '--format-only', '--submission-dir', out, '--cfg-options', *SMALL,
        f'test_dataloader.dataset.data_root={root}/',
        'test_dataloader.dataset.ann_file=kitti_infos_test.pkl',
        'test_dataloader.dataset.data_prefix.img=testing/image_2',
        'test_dataloader.num_workers=0',
        'test_dataloader.persistent_workers=False',
        f'test_evaluator.ann_file={root}/kitti_infos_test.pkl')
    assert proc.returncode == 0, proc.stderr[-3000:]
    files = sorted(p.name for p in (out / 'pred_instances_3d').iterdir())
    assert files == [f'{i:06d}.txt' for i in range(NUM_TEST)]


def test_show_dir_writes_a_picture_per_frame_and_evaluates(tmp_path):
    root, ckpt = demo_root_and_checkpoint(tmp_path, 2, 0)
    show_dir = tmp_path / 'pictures'
    proc = run_tool_script(
        'test.py', CONFIG, ckpt, '--work-dir', tmp_path / 'work',
        '--show-dir', show_dir, '--cfg-options', *SMALL,
        # random weights: keep every query so that each frame has boxes
        # (mmdet3d's visualizer writes no file for a frame without any)
        'model.test_cfg.score_thr=0.0',
        f'test_dataloader.dataset.data_root={root}/',
        'test_dataloader.num_workers=0',
        'test_dataloader.persistent_workers=False',
        f'test_evaluator.ann_file={root}/kitti_infos_val.pkl')
    assert proc.returncode == 0, proc.stderr[-3000:]
    pictures = sorted(p.name for p in show_dir.rglob('*.png'))
    assert pictures == ['000001.png', '000001_2d.png', '000002.png',
                        '000002_2d.png'], pictures
    # the evaluation ran: mmengine logs the metrics of the test
    assert 'Car_3D_AP40_moderate_strict' in proc.stdout + proc.stderr
