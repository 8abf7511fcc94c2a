# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Config loading and runner building of ``tools/train.py`` and
``tools/test.py`` (mmdet3d's tools repeat this code in each script).

Both tools build ``MonoDGPRunner`` (weights-only checkpoints) for every
config that does not name its own ``runner_type``, the peer models' too."""
import datetime
import os.path as osp

import torch
import torch.distributed as torch_dist
from mmengine.config import Config
from mmengine.registry import RUNNERS

__all__ = ['load_cfg', 'build_runner', 'setup_cpu_distributed']


def load_cfg(args) -> Config:
    """``args.config`` with ``--launcher``, ``--cfg-options``,
    ``--trust-checkpoint`` and ``--work-dir`` applied (default work dir:
    ``./work_dirs/<config>``)."""
    cfg = Config.fromfile(args.config)
    cfg.launcher = args.launcher
    if args.cfg_options is not None:
        cfg.merge_from_dict(args.cfg_options)
    if getattr(args, 'trust_checkpoint', False):
        cfg.trust_checkpoint = True
    if args.work_dir is not None:
        cfg.work_dir = args.work_dir
    elif cfg.get('work_dir', None) is None:
        cfg.work_dir = osp.join('./work_dirs',
                                osp.splitext(osp.basename(args.config))[0])
    return cfg


def setup_cpu_distributed(cfg: Config) -> None:
    """Lets ``--launcher pytorch`` run on machines without CUDA (gloo).

    mmengine 0.10 calls ``torch.cuda.set_device`` in ``init_dist`` (absent
    from a CPU-only torch) and gives DDP ``device_ids=[LOCAL_RANK]``, which
    DDP refuses for a CPU module. So, without CUDA, the process group is
    created here with the config's backend (``gloo`` unless a CPU-capable
    one is set) before the runner would, and the DDP wrapper gets
    ``device_ids=None``. A no-op with CUDA or without a launcher.

    Args:
        cfg (Config): The run's config, changed in place.
    """
    if cfg.get('launcher', 'none') == 'none' or torch.cuda.is_available():
        return
    env_cfg = dict(cfg.get('env_cfg') or {})
    dist_cfg = dict(env_cfg.get('dist_cfg') or {})
    if dist_cfg.get('backend', 'nccl') == 'nccl':
        dist_cfg['backend'] = 'gloo'
    cfg.env_cfg = dict(env_cfg, dist_cfg=dist_cfg)
    wrapper_cfg = cfg.get('model_wrapper_cfg') or dict(
        type='MMDistributedDataParallel', broadcast_buffers=False,
        find_unused_parameters=cfg.get('find_unused_parameters', False))
    wrapper_cfg.setdefault('device_ids', None)
    cfg.model_wrapper_cfg = wrapper_cfg
    if cfg.launcher == 'pytorch' and not torch_dist.is_initialized():
        init_args = dict(dist_cfg)
        if init_args.get('timeout') is not None:  # seconds, as mmengine
            init_args['timeout'] = datetime.timedelta(
                seconds=init_args['timeout'])
        torch_dist.init_process_group(**init_args)


def build_runner(cfg: Config):
    """``MonoDGPRunner``, or the config's ``runner_type``."""
    from .. import MonoDGPRunner
    setup_cpu_distributed(cfg)
    if 'runner_type' not in cfg:
        return MonoDGPRunner.from_cfg(cfg)
    return RUNNERS.build(cfg)
