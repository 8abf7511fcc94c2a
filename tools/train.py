# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Train a detector with mmengine's runner (mirrors mmdet3d's tools/train.py).

    python tools/train.py CONFIG [--work-dir DIR] [--resume [CKPT]] [--amp]
        [--auto-scale-lr] [--sync-bn {none,torch,mmcv}] [--trust-checkpoint]
        [--cfg-options k=v ...] [--launcher {none,pytorch,slurm,mpi}]
        [--debug]

Bad input (config, checkpoint, data) ends with one line and exit status 2.
"""
import argparse
import logging
import os
import os.path as osp
import sys

# configs import the plugin as projects.MonoDGP.monodgp: the repo root must
# be importable even without an installed copy
sys.path.insert(0, osp.dirname(osp.dirname(osp.abspath(__file__))))

import torch  # noqa: E402
from mmengine.config import Config, DictAction  # noqa: E402
from mmengine.logging import print_log  # noqa: E402

from projects.MonoDGP.monodgp.apis.cli import (  # noqa: E402
    add_debug_argument, run_tool)
from projects.MonoDGP.monodgp.errors import InputError  # noqa: E402
from tools.runner_utils import build_runner, load_cfg  # noqa: E402


def parse_args(argv=None):
    parser = argparse.ArgumentParser(description='Train a 3D detector')
    parser.add_argument('config', help='train config file path')
    parser.add_argument('--work-dir', help='the dir to save logs and models')
    parser.add_argument(
        '--amp', action='store_true', help='mixed precision training')
    parser.add_argument(
        '--sync-bn', '--sync_bn', dest='sync_bn', default='none',
        choices=['none', 'torch', 'mmcv'], help='convert BN to SyncBN')
    parser.add_argument(
        '--auto-scale-lr', action='store_true',
        help='scale the lr linearly with the total batch size')
    parser.add_argument(
        '--resume', nargs='?', type=str, const='auto',
        help='resume from CKPT, or from the latest checkpoint of the work '
        'dir when no CKPT is given')
    parser.add_argument(
        '--trust-checkpoint', action='store_true',
        help='read load_from / resume checkpoints with the full pickle '
        '(runs their code): only for files you trust')
    parser.add_argument(
        '--cfg-options', nargs='+', action=DictAction,
        help='override config settings, key=value')
    parser.add_argument(
        '--launcher', choices=['none', 'pytorch', 'slurm', 'mpi'],
        default='none', help='job launcher')
    parser.add_argument('--local_rank', '--local-rank', type=int, default=0)
    add_debug_argument(parser)
    args = parser.parse_args(argv)
    if 'LOCAL_RANK' not in os.environ:
        os.environ['LOCAL_RANK'] = str(args.local_rank)
    return args


def build_cfg(args) -> Config:
    """The config with the command-line switches applied."""
    cfg = load_cfg(args)
    if args.amp and not torch.cuda.is_available():
        raise InputError(
            '--amp needs a CUDA device: mmengine 0.10\'s AmpOptimWrapper has '
            'no CPU path')
    if args.amp:
        optim_type = cfg.optim_wrapper.get('type', 'OptimWrapper')
        if optim_type == 'AmpOptimWrapper':
            print_log('AMP training is already enabled in your config.',
                      logger='current', level=logging.WARNING)
        else:
            assert optim_type == 'OptimWrapper', (
                '`--amp` is only supported with `OptimWrapper`, got '
                f'{optim_type}.')
            cfg.optim_wrapper.type = 'AmpOptimWrapper'
            cfg.optim_wrapper.loss_scale = 'dynamic'
    if args.sync_bn != 'none':
        cfg.sync_bn = args.sync_bn
    if args.auto_scale_lr:
        if not ('auto_scale_lr' in cfg and 'base_batch_size'
                in cfg.auto_scale_lr):
            raise RuntimeError('Can not find "auto_scale_lr" or '
                               '"auto_scale_lr.base_batch_size" in your '
                               'configuration file.')
        cfg.auto_scale_lr.enable = True
    if args.resume == 'auto':
        cfg.resume = True
        cfg.load_from = None
    elif args.resume is not None:
        cfg.resume = True
        cfg.load_from = args.resume
    return cfg


def main(argv=None):
    args = parse_args(argv)
    cfg = build_cfg(args)
    runner = build_runner(cfg)
    runner.train()
    return runner


if __name__ == '__main__':
    sys.exit(run_tool(main))
