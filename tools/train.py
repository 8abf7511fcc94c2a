# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Train a detector with mmengine's runner (mirrors mmdet3d's tools/train.py).

    python tools/train.py CONFIG [--work-dir DIR] [--resume [CKPT]] [--amp]
        [--auto-scale-lr] [--sync-bn {none,torch,mmcv}] [--trust-checkpoint]
        [--cfg-options k=v ...] [--launcher {none,pytorch,slurm,mpi}]
        [--debug]

Bad input (config, checkpoint, data) ends with one line and exit status 2.
"""
import argparse
import os
import os.path as osp
import sys

# configs import the plugin as projects.MonoDGP.monodgp: the repo root must
# be importable even without an installed copy
sys.path.insert(0, osp.dirname(osp.dirname(osp.abspath(__file__))))

from mmengine.config import Config, DictAction  # noqa: E402

from projects.MonoDGP.monodgp.apis.cli import (  # noqa: E402
    add_debug_argument, run_tool)
from projects.MonoDGP.monodgp.apis.runner_builder import (  # noqa: E402
    build_runner, distributed_run, load_cfg)
from projects.MonoDGP.monodgp.apis.tool_configs import (  # noqa: E402
    cfg_for_training)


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
    parser.add_argument('--local_rank', '--local-rank', type=int, default=0,
                        help='set by the launcher')
    add_debug_argument(parser)
    args = parser.parse_args(argv)
    if 'LOCAL_RANK' not in os.environ:
        os.environ['LOCAL_RANK'] = str(args.local_rank)
    return args


def build_cfg(args) -> Config:
    """The config with the command-line switches applied."""
    return cfg_for_training(load_cfg(args), args.amp, args.sync_bn,
                            args.auto_scale_lr, args.resume)


def main(argv=None):
    args = parse_args(argv)
    cfg = build_cfg(args)
    runner = build_runner(cfg)
    with distributed_run():
        runner.train()
    return runner


if __name__ == '__main__':
    sys.exit(run_tool(main))
