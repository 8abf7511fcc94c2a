# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Time the CPU Waymo metric beside the official op on a synthetic set.

    python tools/analysis_tools/benchmark_waymo_eval.py [--frames 13000]
        [--boxes 10] [--vehicle-iou-thrs 0.7] [--waymo-venv-python PATH]
        [--cpus 1] [--json PATH]

Builds one synthetic Waymo front-camera set (every range bin, objects at
the 30 / 50 m edges, LEVEL_2, duplicates, pi flips, wrong classes, scores
on the cutoff grid, empty frames), times ``MonoDGPWaymoMetric.compute_metrics``
and, with ``--waymo-venv-python``, the official op on the same boxes, each
in a child process pinned to ``--cpus``, and prints a markdown table
(time, peak memory, largest AP / APH difference). See
``projects/MonoDGP/benchmarks/waymo_eval.py``.
"""
import argparse
import datetime
import json
import os
import os.path as osp
import sys

sys.path.insert(0, osp.dirname(osp.dirname(osp.dirname(osp.abspath(
    __file__)))))

from projects.MonoDGP.benchmarks.machine import (  # noqa: E402
    add_markdown_argument, cpu_model, markdown_header, write_markdown)


def parse_args(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--frames', type=int, default=13000,
                        help='frames of the synthetic set (Waymo val size)')
    parser.add_argument('--boxes', type=int, default=10,
                        help='mean ground truths per frame')
    parser.add_argument('--seed', type=int, default=0,
                        help='seed of the synthetic set')
    parser.add_argument('--vehicle-iou-thrs', type=float, nargs='+',
                        default=[0.7],
                        help='vehicle IoU thresholds, one op call each')
    parser.add_argument('--waymo-venv-python',
                        help='python of a venv with waymo-open-dataset')
    parser.add_argument('--cpus', type=int, nargs='+', default=[1],
                        help='CPUs the children are pinned to (-1: none)')
    parser.add_argument('--json', help='also write the report here')
    add_markdown_argument(parser)
    return parser.parse_args(argv)


def main(argv=None):
    args = parse_args(argv)
    started = datetime.datetime.now(datetime.timezone.utc)
    load_before = os.getloadavg()[0]
    from projects.MonoDGP.benchmarks.waymo_eval import (
        benchmark_waymo_eval, format_report)
    cpus = None if args.cpus == [-1] else args.cpus
    report = benchmark_waymo_eval(args.frames, args.boxes, args.seed,
                                  args.vehicle_iou_thrs,
                                  args.waymo_venv_python, cpus)
    pinned = ('unpinned' if cpus is None else
              f'pinned to CPU {",".join(map(str, cpus))}')
    machine = (f'{cpu_model()}, {os.cpu_count()} CPUs, {pinned}, load '
               f'average {os.getloadavg()[0]:.2f} at the end')
    text = '\n'.join(format_report(report, machine))
    print(text)
    if args.markdown:
        write_markdown(args.markdown,
                       markdown_header('Waymo evaluation', started=started,
                                       load_before=load_before), text)
    if args.json:
        with open(args.json, 'w') as f:
            json.dump(report, f, indent=1)


if __name__ == '__main__':
    main()
