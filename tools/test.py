# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Test a detector with mmengine's runner (mirrors mmdet3d's tools/test.py).

    python tools/test.py CONFIG CHECKPOINT [--work-dir DIR] [--show-dir DIR]
        [--score-thr T] [--format-only --submission-dir DIR]
        [--trust-checkpoint] [--cfg-options k=v ...] [--launcher ...]
        [--debug]

``--score-thr T`` keeps the detections whose class probability is at least
T (the same definition as ``tools/infer.py``). For a model with its own
threshold (MonoDGP: ``model.test_cfg.score_thr``, the official 0.2) it
replaces that threshold, so it applies to the evaluation too, and the
pictures show every detection the model keeps; for a model without one
(SMOKE, MonoFlex) it is the threshold of the pictures only. Bad input
ends with one line and exit status 2.
"""
import argparse
import os
import os.path as osp
import sys

sys.path.insert(0, osp.dirname(osp.dirname(osp.abspath(__file__))))

from mmengine.config import Config, ConfigDict, DictAction  # noqa: E402

from projects.MonoDGP.monodgp.apis.cli import (  # noqa: E402
    add_debug_argument, run_tool)
from projects.MonoDGP.monodgp.errors import InputError  # noqa: E402
from tools.runner_utils import build_runner, load_cfg  # noqa: E402

#: Picture threshold of mmdet3d's visualisation hook (its default), for
#: models without a threshold of their own and no --score-thr.
DEFAULT_PICTURE_THR = 0.1
#: Files the visualisation hook writes.
PICTURE_SUFFIXES = ('.png', '.jpg')


def parse_args(argv=None):
    parser = argparse.ArgumentParser(description='Test (and eval) a model')
    parser.add_argument('config', help='test config file path')
    parser.add_argument('checkpoint', help='checkpoint file')
    parser.add_argument('--work-dir', help='the dir to save evaluation logs')
    parser.add_argument('--show', action='store_true', help='show results')
    parser.add_argument(
        '--show-dir', help='directory where painted images will be saved')
    parser.add_argument(
        '--score-thr', type=float, default=None,
        help='keep detections with a class probability >= this (default: '
        'the model\'s own threshold, see the module docstring)')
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
    parser.add_argument(
        '--trust-checkpoint', action='store_true',
        help='read the checkpoint with the full pickle (runs its code): '
        'only for files you trust')
    parser.add_argument('--cfg-options', nargs='+', action=DictAction)
    parser.add_argument(
        '--launcher', choices=['none', 'pytorch', 'slurm', 'mpi'],
        default='none')
    parser.add_argument('--local_rank', '--local-rank', type=int, default=0)
    add_debug_argument(parser)
    args = parser.parse_args(argv)
    if args.show_dir:
        # mmdet3d's hook puts a relative folder under work_dir/<timestamp>
        args.show_dir = osp.abspath(args.show_dir)
    if 'LOCAL_RANK' not in os.environ:
        os.environ['LOCAL_RANK'] = str(args.local_rank)
    return args


def trigger_visualization_hook(cfg: Config, args) -> Config:
    default_hooks = cfg.default_hooks
    if 'visualization' not in default_hooks:
        raise InputError(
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
    hook['score_thr'] = picture_threshold(cfg, args.score_thr)
    return cfg


def model_has_threshold(cfg: Config) -> bool:
    """Whether the model drops detections below a score itself."""
    return 'score_thr' in (cfg.model.get('test_cfg') or {})


def apply_score_thr(cfg: Config, score_thr) -> None:
    """``--score-thr`` as the model's own threshold, where it has one."""
    if score_thr is not None and model_has_threshold(cfg):
        cfg.model.test_cfg.score_thr = float(score_thr)


def picture_threshold(cfg: Config, score_thr) -> float:
    """Threshold of the pictures: none on top of the model's own."""
    if model_has_threshold(cfg):
        return 0.0
    return DEFAULT_PICTURE_THR if score_thr is None else float(score_thr)


def report_empty_pictures(show_dir: str, cfg: Config) -> None:
    """Say so when ``--show-dir`` got no picture at all."""
    found = [
        name for _, _, files in os.walk(show_dir) for name in files
        if name.endswith(PICTURE_SUFFIXES)
    ]
    if not found:
        thr = (cfg.model.test_cfg.score_thr if model_has_threshold(cfg)
               else cfg.default_hooks.visualization.score_thr)
        print(f'No picture was written to {show_dir}: no frame had a '
              f'detection with a class probability >= {thr:g} (mmdet3d\'s '
              'visualiser skips such frames); lower --score-thr to see '
              'weaker detections.', file=sys.stderr)


def build_cfg(args) -> Config:
    cfg = load_cfg(args)
    cfg.load_from = args.checkpoint
    apply_score_thr(cfg, args.score_thr)
    if args.show or args.show_dir:
        cfg = trigger_visualization_hook(cfg, args)
    if args.format_only:
        if not args.submission_dir:
            raise InputError('--format-only needs --submission-dir')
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
    if not osp.isfile(args.checkpoint):
        raise FileNotFoundError(f'Checkpoint {args.checkpoint} does not exist')
    runner = build_runner(cfg)
    metrics = runner.test()
    provenance = getattr(runner, 'checkpoint_provenance', None)
    if provenance:
        print(f'These metrics are of {provenance}.')
    if args.show_dir:
        report_empty_pictures(args.show_dir, cfg)
    return metrics


if __name__ == '__main__':
    sys.exit(run_tool(main))
