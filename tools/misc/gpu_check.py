# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Check a CUDA GPU before training MonoDGP on it (the project never needs
one); exit status 1 when any check fails.

    python tools/misc/gpu_check.py [--config CFG] [--json PATH]
        [--checks NAME ...] [--device {cuda,cpu}]

Checks (``projects/MonoDGP/benchmarks/gpu_checks.py``, each with its figure
and bound): environment (torch, CUDA, mmcv's ops and this GPU's
architecture); mmcv's CUDA deformable-attention kernel against the CPU
samplers (forward and gradients, TF32 off, points outside the maps); the
whole model on CPU and CUDA with the same weights (raw outputs, the 35
loss terms, matches, per-module gradient norms); 5 training steps each of
fp32, fp16 AMP and bf16 AMP (finite, loss scale above 1); one batch
overfitted (loss halved in 100 iterations); step time, images/s and peak
memory per precision at batch 8 x 384x1280, and batch-1 latency; a
single-process NCCL DDP for 3 steps; numba's CUDA IoU against the CPU
port; a weights-only save and resume on the GPU. Random weights
(pretrained off), synthetic batches. It has not yet run on a GPU (none was
available to this project).

``--device cpu`` runs the same checks against CPU stand-ins (to test this
tool without a GPU); ``--plant`` plants an error to show that a check
fails. Prints a table; ``--json`` writes the report (``checks``: ``name``,
``passed``, ``figure``, ``bound``, ``note``).
"""
import argparse
import dataclasses
import json
import os.path as osp
import sys
import time

import torch

sys.path.insert(0, osp.dirname(osp.dirname(osp.dirname(osp.abspath(
    __file__)))))

from projects.MonoDGP.benchmarks.gpu_checks import (  # noqa: E402
    CHECKS, PLANTS, CheckSettings, run_checks)
from projects.MonoDGP.benchmarks.model_calls import \
    load_config  # noqa: E402

DEFAULT_CONFIG = 'projects/MonoDGP/configs/monodgp_kitti.py'
EXIT_FAILED, EXIT_NO_CUDA = 1, 2


def parse_args(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--config', default=DEFAULT_CONFIG,
                        help='model config (default: %(default)s)')
    parser.add_argument('--device', default='cuda', choices=('cuda', 'cpu'),
                        help='cpu: the same checks with CPU stand-ins')
    parser.add_argument('--checks', nargs='+', choices=tuple(CHECKS),
                        default=tuple(CHECKS), metavar='NAME',
                        help='the checks to run (default: all of '
                        f'{", ".join(CHECKS)})')
    parser.add_argument('--shape', nargs=2, type=int, default=(384, 1280),
                        metavar=('H', 'W'),
                        help='input of the model and overfit checks')
    parser.add_argument('--bench-shape', nargs=2, type=int,
                        default=(384, 1280), metavar=('H', 'W'),
                        help='input of the speed rows')
    parser.add_argument('--bench-batch', type=int, default=8,
                        help='batch of the training speed rows')
    parser.add_argument('--steps', type=int, default=5,
                        help='training steps per precision')
    parser.add_argument('--overfit-iters', type=int, default=100,
                        help='iterations of the one-batch overfit')
    parser.add_argument('--runs', type=int, default=10,
                        help='timed runs of each speed row')
    parser.add_argument('--plant', choices=PLANTS,
                        help='plant an error (to show that a check fails)')
    parser.add_argument('--json', help='write the report to this file')
    parser.add_argument('--cfg-options', nargs='+', default=(),
                        metavar='KEY=VALUE',
                        help='override config settings')
    return parser.parse_args(argv)


def main(argv=None) -> int:
    args = parse_args(argv)
    if args.device == 'cuda' and not torch.cuda.is_available():
        print('gpu_check: no CUDA device visible to torch '
              f'{torch.__version__}; nothing checked', file=sys.stderr)
        return EXIT_NO_CUDA
    settings = CheckSettings(
        cfg=load_config(args.config, args.cfg_options), device=args.device,
        shape=tuple(args.shape), bench_shape=tuple(args.bench_shape),
        bench_batch=args.bench_batch, steps=args.steps,
        overfit_iters=args.overfit_iters, runs=args.runs, plant=args.plant)
    start = time.perf_counter()
    checks = run_checks(settings, args.checks)
    failed = [c.name for c in checks if c.passed is False]
    device = torch.cuda.get_device_name() if args.device == 'cuda' \
        else 'cpu'
    report = dict(
        device=device, config=args.config, torch=torch.__version__,
        cuda=torch.version.cuda,
        seconds=round(time.perf_counter() - start, 1), passed=not failed,
        failed=failed, checks=[dataclasses.asdict(c) for c in checks])
    print('| check | passed | figure | bound |\n|---|---|---|---|')
    for c in checks:
        mark = {True: 'yes', False: '**NO**', None: 'n/a'}[c.passed]
        print(f'| {c.name} | {mark} | {c.figure} | {c.bound} |')
    print(f'{len(checks)} checks on {report["device"]} in '
          f'{report["seconds"]} s: ' + (f'FAILED {", ".join(failed)}'
                                        if failed else 'all passed'))
    if args.json:
        with open(args.json, 'w') as f:
            json.dump(report, f, indent=2, default=str)
    return EXIT_FAILED if failed else 0


if __name__ == '__main__':
    sys.exit(main())
