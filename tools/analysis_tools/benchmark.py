# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Cost of monocular 3D detectors: parameters, MACs, latency, training step.

For each config (a file, or a folder whose ``*.py`` outside ``_base_`` are
all taken) prints a markdown table and writes a JSON of the measurements of
``projects.MonoDGP.benchmarks.benchmark`` (its docstring says what
each key means); with several configs each runs in its own subprocess (so
that one config's memory does not hide the next one's peak). With
``--official`` the official code is timed in the same run, before and
after the plugin (the runs pooled), and every backend's ratio to it is
printed.

Usage::

    python tools/analysis_tools/benchmark.py CONFIG [CONFIG ...]
        [--device cpu|cuda] [--shape 384 1280] [--batch 1] [--threads N]
        [--runs 20] [--warmup 3] [--train-batch 2 8] [--train-runs 3]
        [--no-train] [--no-flops] [--json PATH] [--markdown PATH]
        [--profile DIR]
        [--backend torch torch-bf16 torch-fused torch-bf16-fused onnxruntime
         openvino openvino-bf16 onnxruntime-int8 openvino-int8]
        [--official [OFFICIAL_DIR]] [--official-harness PATH]
"""
import argparse
import datetime
import json
import os
import os.path as osp
import subprocess
import sys
import tempfile

import torch

REPO_ROOT = osp.dirname(osp.dirname(osp.dirname(osp.abspath(__file__))))
sys.path.insert(0, REPO_ROOT)

from projects.MonoDGP.benchmarks.benchmark import (  # noqa: E402
    BACKENDS, BenchmarkSettings, benchmark_config, bracketed_official,
    environment, expand_configs, official_timings)
from projects.MonoDGP.benchmarks.machine import (  # noqa: E402
    add_markdown_argument, markdown_header, write_markdown)

#: the official code's CPU harness (shared/ beside the clone)
DEFAULT_HARNESS = osp.join(REPO_ROOT, '..', 'shared', 'tools',
                           'official_cpu_harness.py')
DEFAULTS = BenchmarkSettings()


def parse_args(argv=None):
    """Command-line arguments."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('configs', nargs='+', help='config files or folders')
    parser.add_argument('--device', default=DEFAULTS.device,
                        choices=['cpu', 'cuda'], help='where the models run')
    parser.add_argument('--shape', type=int, nargs=2,
                        default=list(DEFAULTS.shape),
                        metavar=('H', 'W'), help='network input size')
    parser.add_argument('--batch', type=int, default=DEFAULTS.batch,
                        help='inference batch size')
    parser.add_argument('--threads', type=int, default=None,
                        help='torch intra-op threads (default: torch)')
    parser.add_argument('--runs', type=int, default=DEFAULTS.runs,
                        help='timed inference runs')
    parser.add_argument('--warmup', type=int, default=DEFAULTS.warmup,
                        help='untimed runs before timing')
    parser.add_argument('--train-batch', type=int, nargs='*',
                        default=list(DEFAULTS.train_batch),
                        help='batch sizes of the training-step timing')
    parser.add_argument('--train-runs', type=int,
                        default=DEFAULTS.train_runs,
                        help='timed training steps per batch (after 1 warm)')
    parser.add_argument('--num-gts', type=int, default=DEFAULTS.num_gts,
                        help='ground-truth objects per training image')
    parser.add_argument('--no-train', action='store_true',
                        help='skip the training-step timing')
    parser.add_argument('--no-flops', action='store_true',
                        help='skip the MAC counts')
    parser.add_argument('--json', help='write the results to this file')
    add_markdown_argument(parser)
    parser.add_argument('--profile', metavar='DIR',
                        help='write torch.profiler tables of one inference '
                        'and one training step to DIR')
    parser.add_argument('--seed', type=int, default=DEFAULTS.seed,
                        help='seed of the random weights and inputs')
    parser.add_argument('--cfg-options', nargs='+', default=[],
                        metavar='KEY=VALUE',
                        help='override config settings of every config, '
                        'as in tools/train.py')
    parser.add_argument('--backend', nargs='+', default=['torch'],
                        choices=BACKENDS,
                        help='inference backends to time (MonoDGP configs; '
                        'default: torch)')
    parser.add_argument(
        '--official', nargs='?', const=os.environ.get('OFFICIAL_DIR', ''),
        metavar='OFFICIAL_DIR',
        help='also time the official code in this run (DIR/MonoDGP, '
        'DIR/venv; default: $OFFICIAL_DIR)')
    parser.add_argument(
        '--official-harness',
        default=os.environ.get('MONODGP_OFFICIAL_HARNESS', DEFAULT_HARNESS),
        help='official_cpu_harness.py (with --official)')
    parser.add_argument('--in-process', action='store_true',
                        help='benchmark several configs in this process '
                        '(default: one subprocess each, so that one '
                        "config's memory does not hide the next one's peak)")
    return parser.parse_args(argv)


def benchmark_subprocess(path, args):
    """``benchmark_config`` of ``path`` in a fresh Python process."""
    with tempfile.TemporaryDirectory() as tmp:
        out = osp.join(tmp, 'result.json')
        argv = [sys.executable, osp.abspath(__file__), path, '--json', out,
                '--device', args.device, '--shape', *map(str, args.shape),
                '--batch', str(args.batch), '--runs', str(args.runs),
                '--warmup', str(args.warmup), '--train-runs',
                str(args.train_runs), '--num-gts', str(args.num_gts),
                '--seed', str(args.seed), '--train-batch',
                *map(str, args.train_batch)]
        flags = dict(threads=args.threads, profile=args.profile)
        for name, value in flags.items():
            if value:
                argv += [f'--{name}', str(value)]
        argv += [f'--{name.replace("_", "-")}' for name in
                 ('no_train', 'no_flops') if getattr(args, name)]
        argv += ['--backend', *args.backend]
        if args.cfg_options:
            argv += ['--cfg-options', *args.cfg_options]
        subprocess.run(argv, check=True, stdout=subprocess.DEVNULL)
        with open(out) as f:
            return json.load(f)['results'][path]


def _fmt(value, spec):
    return '-' if value is None else format(value, spec)


def _macs_cell(result):
    """mmengine's MACs, or torch's counter where mmengine could not trace."""
    if result.get('macs_g') is None and result.get('macs_g_torch'):
        return f"{result['macs_g_torch']:.2f} (torch counter)"
    return _fmt(result.get('macs_g'), '.2f')


def markdown_table(results):
    """One row per config."""
    rows = [
        '| config | params (M) | trainable (M) | MACs (G) | latency median '
        '/ min / max (s) | train step (s) by batch | peak mem (MiB) |',
        '|---|---|---|---|---|---|---|'
    ]
    for r in results:
        if 'error' in r:
            rows.append(f"| {osp.basename(r['config'])} | failed: "
                        f"{r['error']} | | | | | |")
            continue
        steps = ', '.join(
            f'bs{b}: ' + (_fmt(s.get('median_s'), '.2f')
                          if 'median_s' in s else 'skipped')
            for b, s in r.get('train_steps', {}).items()) or '-'
        rows.append(
            f"| {osp.basename(r['config'])} | {r['params_total'] / 1e6:.3f} "
            f"| {r['params_trainable'] / 1e6:.3f} "
            f"| {_macs_cell(r)} "
            f"| {_spread(r, 'latency_')} | {steps} "
            f"| {_fmt(r['peak_mem_mb'], '.0f')} |")
    return '\n'.join(rows)


def _spread(timed, prefix='', fmt='.3f'):
    """``median / min / max`` of ``timed[prefix + 'median_s']`` etc."""
    return ' / '.join(
        format(timed[f'{prefix}{stat}_s'], fmt)
        for stat in ('median', 'min', 'max'))


def _before_after_row(official, prefix, fmt, empty_cells):
    """The medians of the official runs before and after the plugin."""
    return (f'| official, before / after the plugin |{empty_cells} '
            f"{official[prefix + 'median_before_s']:{fmt}} / "
            f"{official[prefix + 'median_after_s']:{fmt}} (medians) | |")


def latency_table(results, official=None):
    """One row per (config, backend), with the ratio to the official
    median when the official code was timed."""
    rows = [
        '| config | backend | latency median / min / max (s) | ratio to '
        'official (median) |', '|---|---|---|---|'
    ]

    if official:
        rows.append(f"| official MonoDGP | torch {official['torch']} | "
                    f"{_spread(official, 'latency_')} | 1.00 |")
        if 'latency_median_before_s' in official:
            rows.append(_before_after_row(official, 'latency_', '.3f', ' |'))
    for r in results:
        for backend, timed in r.get('backends', {}).items():
            ratio = '-'
            if official:
                ratio = format(
                    timed['latency_median_s'] /
                    official['latency_median_s'], '.2f')
            rows.append(f"| {osp.basename(r['config'])} | {backend} | "
                        f"{_spread(timed, 'latency_')} | {ratio} |")
    return '\n'.join(rows)


def train_table(results, batch, official=None):
    """The training step at ``batch`` of each config and training backend
    (the CPU sampler: ``torch`` sparse, ``torch-grid-sample`` mmcv's),
    beside the official one when timed."""
    rows = [
        f'| config | backend | train step bs{batch} median / min / max (s) '
        '| ratio to official (median) |', '|---|---|---|---|'
    ]
    if official:
        rows.append('| official MonoDGP | | '
                    f"{_spread(official, 'train_step_', '.2f')} | 1.00 |")
        if 'train_step_median_before_s' in official:
            rows.append(_before_after_row(official, 'train_step_', '.2f',
                                          ' |'))
    for r in results:
        by_backend = r.get('train_steps_by_backend') or {
            'torch': r.get('train_steps', {})}
        for backend, steps in by_backend.items():
            timed = steps.get(str(batch))
            if not timed or 'median_s' not in timed:
                continue
            ratio = '-' if not official else \
                f"{timed['median_s'] / official['train_step_median_s']:.2f}"
            rows.append(f"| {osp.basename(r['config'])} | {backend} | "
                        f"{_spread(timed, fmt='.2f')} | {ratio} |")
    return '\n'.join(rows)


def main(argv=None):
    """Benchmark every config and print / write the results."""
    args = parse_args(argv)
    if args.threads:
        torch.set_num_threads(args.threads)
    settings = BenchmarkSettings.from_namespace(args)
    configs = expand_configs(args.configs)
    load_before = os.getloadavg()[0]
    started = datetime.datetime.now(datetime.timezone.utc)
    official = None
    if args.official is not None:
        print('timing the official code', file=sys.stderr, flush=True)
        official = official_timings(settings)
    results = {}
    for path in configs:
        print(f'benchmarking {path}', file=sys.stderr, flush=True)
        if len(configs) == 1 or args.in_process:
            results[path] = benchmark_config(path, settings)
            continue
        try:
            results[path] = benchmark_subprocess(path, args)
        except subprocess.CalledProcessError as err:  # keep the others
            results[path] = dict(
                config=path,
                error=f'exit status {err.returncode} (traceback above; '
                'run this config alone to reproduce)')
    if official is not None:  # again after: see bracketed_official
        print('timing the official code again', file=sys.stderr, flush=True)
        official = bracketed_official(official, official_timings(settings))
    env = environment(settings)
    env['load_avg_1m_before'] = load_before
    tables = [markdown_table(list(results.values()))]
    if official or len(args.backend) > 1 or args.backend != ['torch']:
        tables.append(latency_table(list(results.values()), official))
    several_train_backends = any(
        len(r.get('train_steps_by_backend', {})) > 1
        for r in results.values())
    if official and 'train_step_median_s' in official:
        tables.append(train_table(list(results.values()),
                                  official['train_batch'], official))
    elif several_train_backends and args.train_batch:
        tables.append(train_table(list(results.values()),
                                  args.train_batch[0]))
    tables.append(', '.join(f'{k}={v}' for k, v in env.items()))
    report = '\n\n'.join(tables)
    print(report)
    if args.markdown:
        write_markdown(args.markdown,
                       markdown_header('Benchmark', started=started,
                                       load_before=load_before), report)
    if args.json:
        os.makedirs(osp.dirname(osp.abspath(args.json)), exist_ok=True)
        with open(args.json, 'w') as f:
            json.dump(dict(environment=env, official=official,
                           results=results), f, indent=2, default=str)
    return results


if __name__ == '__main__':
    sys.exit(any('error' in r for r in main().values()))
