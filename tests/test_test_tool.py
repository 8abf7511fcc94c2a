# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""tools/test.py --format-only writes one KITTI txt per test frame, named
by the frame ids of the infos."""
import importlib.util
import os.path as osp

import torch
from mmdet3d.registry import MODELS
from mmengine.config import Config

from model_utils import set_scope
from projects.MonoDGP.monodgp.converters.kitti_mono import \
    create_kitti_mono_infos
from projects.MonoDGP.monodgp.converters.synthetic_kitti import \
    create_synthetic_kitti

REPO = osp.dirname(osp.dirname(osp.abspath(__file__)))
CONFIG = osp.join(REPO, 'projects/MonoDGP/configs/monodgp_kitti.py')
NUM_TEST = 3
#: a small model and input keep the test fast
SMALL = ['model.backbone.depth=18', 'model.backbone.init_cfg=None',
         'test_dataloader.dataset.pipeline.1.input_size=(256,64)']


def load_tool(name):
    spec = importlib.util.spec_from_file_location(
        name, osp.join(REPO, 'tools', f'{name}.py'))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_format_only_writes_every_test_frame(tmp_path):
    root = tmp_path / 'demo'
    create_synthetic_kitti(str(root), num_train=1, num_val=1,
                           num_test=NUM_TEST, workers=1)
    create_kitti_mono_infos(str(root), str(root), workers=1)
    set_scope()
    cfg = Config.fromfile(CONFIG)
    cfg.model.backbone.update(depth=18, init_cfg=None)
    ckpt = str(tmp_path / 'random.pth')
    torch.save({'state_dict': MODELS.build(cfg.model).state_dict()}, ckpt)
    out = tmp_path / 'submission'
    load_tool('test').main([
        CONFIG, ckpt, '--work-dir', str(tmp_path / 'work'), '--format-only',
        '--submission-dir', str(out), '--cfg-options', *SMALL,
        f'test_dataloader.dataset.data_root={root}/',
        'test_dataloader.dataset.ann_file=kitti_infos_test.pkl',
        'test_dataloader.dataset.data_prefix.img=testing/image_2',
        'test_dataloader.num_workers=0',
        'test_dataloader.persistent_workers=False',
        f'test_evaluator.ann_file={root}/kitti_infos_test.pkl'
    ])
    files = sorted(p.name for p in (out / 'pred_instances_3d').iterdir())
    assert files == [f'{i:06d}.txt' for i in range(NUM_TEST)]
