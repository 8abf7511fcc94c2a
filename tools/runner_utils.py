# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Config loading and runner building shared by tools/train.py and
tools/test.py (mmdet3d's tools repeat this code in each script)."""
import os.path as osp

from mmengine.config import Config
from mmengine.registry import RUNNERS
from mmengine.runner import Runner

__all__ = ['load_cfg', 'build_runner']


def load_cfg(args) -> Config:
    """``args.config`` with ``--launcher``, ``--cfg-options`` and
    ``--work-dir`` applied (default work dir: ``./work_dirs/<config>``)."""
    cfg = Config.fromfile(args.config)
    cfg.launcher = args.launcher
    if args.cfg_options is not None:
        cfg.merge_from_dict(args.cfg_options)
    if args.work_dir is not None:
        cfg.work_dir = args.work_dir
    elif cfg.get('work_dir', None) is None:
        cfg.work_dir = osp.join('./work_dirs',
                                osp.splitext(osp.basename(args.config))[0])
    return cfg


def build_runner(cfg: Config):
    """mmengine's ``Runner``, or the config's ``runner_type``."""
    if 'runner_type' not in cfg:
        return Runner.from_cfg(cfg)
    return RUNNERS.build(cfg)
