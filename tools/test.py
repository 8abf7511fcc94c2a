# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Test a detector with mmengine's runner (mirrors mmdet3d's tools/test.py).

    python tools/test.py CONFIG CHECKPOINT [--work-dir DIR] [--show-dir DIR]
        [--score-thr T] [--format-only --submission-dir DIR]
        [--fuse-conv-bn] [--trust-checkpoint] [--cfg-options k=v ...]
        [--backend torch|onnxruntime|openvino|openvino-bf16] [--threads N]
        [--launcher ...] [--debug]

``--backend onnxruntime|openvino|openvino-bf16`` tests the graph of
``tools/deployment/export_onnx.py`` (CHECKPOINT is the ``.onnx``, CONFIG the
config it was exported from) with the same pipeline and metric: the
accuracy of what a deployment runs (``runner_builder.run_exported_graph``).

``--score-thr T`` is the pictures' threshold, as in mmdet3d's
``tools/test.py``: it never changes what is evaluated. The model's own
threshold is a model setting (MonoDGP: ``--cfg-options
model.test_cfg.score_thr=T``, the official 0.2 on the class probability;
``projects.MonoDGP.monodgp.apis.tool_configs``). Bad input ends with one
line and exit status 2.
"""
import argparse
import os
import os.path as osp
import sys

sys.path.insert(0, osp.dirname(osp.dirname(osp.abspath(__file__))))

from mmengine.config import Config, DictAction  # noqa: E402

from projects.MonoDGP.monodgp.apis.cli import (  # noqa: E402
    add_debug_argument, run_tool)
from projects.MonoDGP.monodgp.apis.runner_builder import (  # noqa: E402
    build_runner, distributed_run, load_cfg, run_exported_graph)
from projects.MonoDGP.monodgp.apis.tool_configs import (  # noqa: E402
    cfg_for_testing, empty_pictures_note)
from projects.MonoDGP.monodgp.deployment.runtimes import (  # noqa: E402
    BACKENDS)
from projects.MonoDGP.monodgp.errors import InputError  # noqa: E402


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
        help='score threshold of the pictures only (default: every '
        'detection the model keeps); the model\'s own threshold is '
        '--cfg-options model.test_cfg.score_thr=T')
    parser.add_argument('--wait-time', type=float, default=2,
                        help='seconds each picture stays open with --show')
    parser.add_argument(
        '--task', type=str, default='mono_det',
        choices=['mono_det', 'multi-view_det', 'lidar_det', 'lidar_seg',
                 'multi-modality_det'],
        help='what the pictures draw (mmdet3d\'s visualisation task)')
    parser.add_argument(
        '--format-only', action='store_true',
        help='only write the KITTI submission files (test split)')
    parser.add_argument(
        '--submission-dir', help='where --format-only writes the txt files')
    parser.add_argument(
        '--fuse-conv-bn', action='store_true',
        help='fold batch norms into their convolutions (faster, same '
        'outputs up to float rounding)')
    parser.add_argument(
        '--trust-checkpoint', action='store_true',
        help='read the checkpoint with the full pickle (runs its code): '
        'only for files you trust')
    parser.add_argument(
        '--backend', default='torch', choices=('torch', ) + BACKENDS,
        help='what runs the network (default: torch; else CHECKPOINT is an '
        'exported .onnx)')
    parser.add_argument('--threads', type=int, default=None,
                        help='threads of the onnxruntime / openvino session')
    parser.add_argument(
        '--cfg-options', nargs='+', action=DictAction,
        help='override config settings, key=value (the model\'s own '
        'threshold: model.test_cfg.score_thr=T)')
    parser.add_argument(
        '--launcher', choices=['none', 'pytorch', 'slurm', 'mpi'],
        default='none', help='job launcher (tools/dist_test.sh: pytorch)')
    parser.add_argument('--local_rank', '--local-rank', type=int, default=0,
                        help='set by the launcher')
    add_debug_argument(parser)
    args = parser.parse_args(argv)
    if 'LOCAL_RANK' not in os.environ:
        os.environ['LOCAL_RANK'] = str(args.local_rank)
    return args


def build_cfg(args) -> Config:
    """The config with the command-line switches applied."""
    torch_model = args.backend == 'torch'
    if not torch_model and args.fuse_conv_bn:
        raise InputError('--fuse-conv-bn is for --backend torch (ONNX '
                         'Runtime and OpenVINO fold batch norms themselves)')
    checkpoint = args.checkpoint if torch_model else None
    return cfg_for_testing(load_cfg(args), checkpoint, args.score_thr,
                           args.show, args.show_dir, args.wait_time,
                           args.task, args.format_only, args.submission_dir,
                           args.fuse_conv_bn)


def main(argv=None):
    args = parse_args(argv)
    cfg = build_cfg(args)
    if not osp.isfile(args.checkpoint):
        raise FileNotFoundError(f'Checkpoint {args.checkpoint} does not exist')
    runner = build_runner(cfg)
    if args.backend != 'torch':
        run_exported_graph(runner, args.checkpoint, args.backend,
                           args.threads)
    with distributed_run():
        metrics = runner.test()
    provenance = getattr(runner, 'checkpoint_provenance', None)
    if provenance:
        print(f'These metrics are of {provenance}.')
    note = args.show_dir and empty_pictures_note(args.show_dir, cfg)
    if note:
        print(note, file=sys.stderr)
    return metrics


if __name__ == '__main__':
    sys.exit(run_tool(main))
