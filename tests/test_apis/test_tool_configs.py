# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""The tools' config switches (``apis/tool_configs.py``): ``--sync-bn`` of
tools/train.py, ``--score-thr`` of tools/test.py (mmdet3d's: the pictures'
threshold) and its empty-picture note, and the demo's fused AdamW."""
import os.path as osp

import pytest
from mmengine.config import Config

from model_utils import DEMO_CONFIG, KITTI_CONFIG, REPO
from projects.MonoDGP.monodgp.apis.tool_configs import (cfg_for_demo,
                                                        cfg_for_testing,
                                                        cfg_for_training,
                                                        empty_pictures_note)

SMOKE_CONFIG = osp.join(REPO, 'configs/smoke_dla34_kitti-mono3d.py')


@pytest.mark.parametrize('impl', ['torch', 'mmcv'])
def test_sync_bn_option_sets_cfg(impl):
    # Runner.wrap_model converts BN with cfg.sync_bn when distributed
    from mmengine.config import Config
    cfg = cfg_for_training(Config.fromfile(KITTI_CONFIG), sync_bn=impl)
    assert cfg.sync_bn == impl
    cfg = cfg_for_training(Config.fromfile(KITTI_CONFIG))
    assert cfg.get('sync_bn') is None


def test_score_thr_is_the_pictures_threshold_only():
    """As in mmdet3d's tools/test.py: --score-thr never changes what is
    evaluated; the model's own threshold is a model setting."""
    default = Config.fromfile(DEMO_CONFIG).model.test_cfg.score_thr
    cfg = cfg_for_testing(Config.fromfile(DEMO_CONFIG), 'ckpt.pth',
                          score_thr=0.3, show_dir='pics')
    assert cfg.model.test_cfg.score_thr == default
    assert cfg.default_hooks.visualization.score_thr == 0.3
    assert osp.isabs(cfg.default_hooks.visualization.test_out_dir)
    # without it: every detection the model keeps is drawn
    cfg = cfg_for_testing(Config.fromfile(DEMO_CONFIG), 'ckpt.pth',
                          show_dir='pics')
    assert cfg.model.test_cfg.score_thr == default
    assert cfg.default_hooks.visualization.score_thr == 0.0
    # a model without a threshold of its own: mmdet3d's default cut
    cfg = cfg_for_testing(Config.fromfile(SMOKE_CONFIG), 'ckpt.pth',
                          show_dir='pics')
    assert cfg.default_hooks.visualization.score_thr == 0.1
    cfg = cfg_for_testing(Config.fromfile(SMOKE_CONFIG), 'ckpt.pth',
                          score_thr=0.3, show_dir='pics')
    assert cfg.default_hooks.visualization.score_thr == 0.3


def test_fuse_conv_bn_adds_the_hook():
    cfg = cfg_for_testing(Config.fromfile(DEMO_CONFIG), 'c.pth',
                          fuse_conv_bn=True)
    assert cfg.custom_hooks[-1] == dict(type='MonoDGPFuseConvBNHook')
    assert len(cfg.custom_hooks) == len(
        Config.fromfile(DEMO_CONFIG).custom_hooks) + 1
    cfg = cfg_for_testing(Config.fromfile(DEMO_CONFIG), 'c.pth')
    assert all(h.type != 'MonoDGPFuseConvBNHook' for h in cfg.custom_hooks)


def test_empty_picture_folder_is_reported(tmp_path):
    cfg = cfg_for_testing(Config.fromfile(DEMO_CONFIG), 'c.pth',
                          show_dir=str(tmp_path / 'pics'))
    (tmp_path / 'pics').mkdir()
    note = empty_pictures_note(str(tmp_path / 'pics'), cfg)
    assert 'No picture was written' in note
    assert 'model.test_cfg.score_thr = 0.2' in note and '--score-thr' in note
    (tmp_path / 'pics' / '000001.png').write_bytes(b'x')
    assert empty_pictures_note(str(tmp_path / 'pics'), cfg) is None
    cfg = cfg_for_testing(Config.fromfile(SMOKE_CONFIG), 'c.pth',
                          score_thr=0.4, show_dir=str(tmp_path / 'pics'))
    note = empty_pictures_note(str(tmp_path / 'none'), cfg)
    assert 'scored above 0.4' in note and 'test_cfg' not in note


def demo(fused_adamw, cfg_options=None):
    return cfg_for_demo(Config.fromfile(DEMO_CONFIG), 'data/demo_kitti',
                        'work', 10, fused_adamw, cfg_options)


def test_demo_takes_fused_adamw_where_torch_has_it():
    assert demo(True).optim_wrapper.optimizer.get('fused') is True
    assert demo(False).optim_wrapper.optimizer.get('fused') is None
    cfg = demo(True, {'optim_wrapper.optimizer.fused': False})
    assert cfg.optim_wrapper.optimizer.fused is False
