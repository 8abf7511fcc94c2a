# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Test a detector with mmengine's runner (mirrors mmdet3d's tools/test.py).

    python tools/test.py CONFIG CHECKPOINT [--work-dir DIR] [--show-dir DIR]
        [--score-thr 0.1] [--format-only --submission-dir DIR]
        [--cfg-options k=v ...] [--launcher ...]
"""
import argparse
import os
import os.path as osp
import sys

sys.path.insert(0, osp.dirname(osp.dirname(osp.abspath(__file__))))

from mmengine.config import Config, ConfigDict, DictAction  # noqa: E402
from tools.runner_utils import build_runner, load_cfg  # noqa: E402


def parse_args(argv=None):
    parser = argparse.ArgumentParser(description='Test (and eval) a model')
    parser.add_argument('config', help='test config file path')
    parser.add_argument('checkpoint', help='checkpoint file')
    parser.add_argument('--work-dir', help='the dir to save evaluation logs')
    parser.add_argument('--show', action='store_true', help='show results')
    parser.add_argument(
        '--show-dir', help='directory where painted images will be saved')
    parser.add_argument(
        '--score-thr', type=float, default=0.1, help='bbox score threshold')
    parser.add_argument('--wait-time', type=float, default=2)
    parser.add_argument(
        '--task', type=str, default='mono_det',
        choices=['mono_det', 'multi-view_det', 'lidar_det', 'lidar_seg',
                 'multi-modality_det'])
    parser.add_argument(
        '--format-only', action='store_true',
        help='only write the KITTI submission files (test split)')
    parser.add_argument(
        '--submission-dir', help='where --format-only writes the txt files')
    parser.add_argument('--cfg-options', nargs='+', action=DictAction)
    parser.add_argument(
        '--launcher', choices=['none', 'pytorch', 'slurm', 'mpi'],
        default='none')
    parser.add_argument('--local_rank', '--local-rank', type=int, default=0)
    args = parser.parse_args(argv)
    if 'LOCAL_RANK' not in os.environ:
        os.environ['LOCAL_RANK'] = str(args.local_rank)
    return args


def trigger_visualization_hook(cfg: Config, args) -> Config:
    default_hooks = cfg.default_hooks
    if 'visualization' not in default_hooks:
        raise RuntimeError(
            'VisualizationHook must be included in default_hooks. Refer to '
            'usage "visualization=dict(type=\'Det3DVisualizationHook\')"')
    hook = default_hooks['visualization']
    hook['draw'] = True
    if args.show:
        hook['show'] = True
        hook['wait_time'] = args.wait_time
    if args.show_dir:
        hook['test_out_dir'] = args.show_dir
    hook['vis_task'] = args.task
    hook['score_thr'] = args.score_thr
    return cfg


def build_cfg(args) -> Config:
    cfg = load_cfg(args)
    cfg.load_from = args.checkpoint
    if args.show or args.show_dir:
        cfg = trigger_visualization_hook(cfg, args)
    if args.format_only:
        if not args.submission_dir:
            raise ValueError('--format-only needs --submission-dir')
        evaluators = cfg.test_evaluator
        if isinstance(evaluators, (dict, ConfigDict)):
            evaluators = [evaluators]
        for evaluator in evaluators:
            evaluator['format_only'] = True
            evaluator['submission_prefix'] = args.submission_dir
    return cfg


def main(argv=None):
    args = parse_args(argv)
    cfg = build_cfg(args)
    runner = build_runner(cfg)
    return runner.test()


if __name__ == '__main__':
    main()
