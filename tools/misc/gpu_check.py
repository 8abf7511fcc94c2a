# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""One short check of MonoDGP on a CUDA GPU (the project never needs one).

    python tools/misc/gpu_check.py [--config CFG] [--shape 384 1280]
        [--train-iters 5] [--runs 50] [--warmup 10] [--json PATH]

1. mmcv's compiled deformable-attention kernel is used on CUDA (calls of
   ``MultiScaleDeformableAttnFunction`` are counted), not the fallback;
2. CPU and CUDA give the same network outputs for the same weights and
   image (max absolute and relative difference per output);
3. a few training iterations on CUDA with random ground truth run and
   give finite losses;
4. inference latency at batch 1, synchronised, median of ``--runs`` after
   ``--warmup``.

Random weights (pretrained off) and the synthetic batches of
``tools/analysis_tools/benchmark.py`` (``projects.MonoDGP.monodgp.analysis``).
Prints a table with the card; ``--device cpu`` runs the same steps on CPU
only (to test this script without a GPU). ``CFG`` defaults to
``projects/MonoDGP/configs/monodgp_kitti.py``.
"""
import argparse
import json
import os.path as osp
import statistics
import sys

import torch

sys.path.insert(0, osp.dirname(osp.dirname(osp.dirname(osp.abspath(
    __file__)))))

from projects.MonoDGP.monodgp.analysis.benchmark import (  # noqa: E402
    BenchmarkSettings, environment, measure_latency)
from projects.MonoDGP.monodgp.analysis.device_check import (  # noqa: E402
    compare_outputs, train_iterations)
from projects.MonoDGP.monodgp.analysis.model_calls import (  # noqa: E402
    build_model, load_config)

DEFAULT_CONFIG = 'projects/MonoDGP/configs/monodgp_kitti.py'
EXIT_NO_CUDA = 2


def parse_args(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--config', default=DEFAULT_CONFIG)
    parser.add_argument('--device', default='cuda', choices=('cuda', 'cpu'))
    parser.add_argument('--shape', nargs=2, type=int, default=(384, 1280),
                        metavar=('H', 'W'))
    parser.add_argument('--train-iters', type=int, default=5)
    parser.add_argument('--train-batch', type=int, default=2)
    parser.add_argument('--runs', type=int, default=50)
    parser.add_argument('--warmup', type=int, default=10)
    parser.add_argument('--json', default=None)
    parser.add_argument('--cfg-options', nargs='+', default=())
    return parser.parse_args(argv)


def benchmark_settings(args) -> BenchmarkSettings:
    """The latency measurement of ``args``, at batch 1."""
    return BenchmarkSettings(
        batch=1, shape=tuple(args.shape), device=args.device, seed=0,
        runs=args.runs, warmup=args.warmup, cfg_options=args.cfg_options)


def main(argv=None) -> dict:
    args = parse_args(argv)
    if args.device == 'cuda' and not torch.cuda.is_available():
        print('gpu_check: no CUDA device visible to torch '
              f'{torch.__version__}; nothing checked', file=sys.stderr)
        sys.exit(EXIT_NO_CUDA)
    shape = tuple(args.shape)
    cfg = load_config(args.config, args.cfg_options)
    model = build_model(cfg, args.device)
    rows, kernel_calls = compare_outputs(model, args.device, shape)
    losses = train_iterations(model, cfg, args.device, shape,
                              args.train_iters, args.train_batch)
    opts = benchmark_settings(args)
    times, _ = measure_latency(model, opts)
    env = environment(opts)
    result = dict(
        device=env.get('gpu', env['machine']), environment=env,
        config=args.config, shape=list(shape),
        kernel_calls=kernel_calls, outputs=rows, train_losses=losses,
        latency_median_s=statistics.median(times),
        latency_min_s=min(times), latency_max_s=max(times), runs=len(times))
    print(f'device: {result["device"]} (torch {env["torch"]}, '
          f'CUDA {torch.version.cuda})')
    print(f'mmcv deformable-attention kernel calls in one forward: '
          f'{kernel_calls}')
    print('| output | shape | max abs diff | max rel diff | finite |')
    print('|---|---|---|---|---|')
    for row in rows:
        print(f'| {row["output"]} | {row["shape"]} | {row["max_abs"]:.3g} '
              f'| {row["max_rel"]:.3g} | {row["finite"]} |')
    print('training losses: ' + ', '.join(f'{v:.4f}' for v in losses))
    print(f'latency bs1 {shape[0]}x{shape[1]}: median '
          f'{result["latency_median_s"] * 1e3:.1f} ms (min '
          f'{result["latency_min_s"] * 1e3:.1f}, max '
          f'{result["latency_max_s"] * 1e3:.1f}, {len(times)} runs)')
    if args.json:
        with open(args.json, 'w') as f:
            json.dump(result, f, indent=2)
    return result


if __name__ == '__main__':
    main()
