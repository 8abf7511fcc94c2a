# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""How much Car AP a given depth error costs, on a converted val split.

    python tools/analysis_tools/depth_error_ap.py
        [--ann-file data/demo_kitti/kitti_infos_val.pkl]
        [--sigmas 0.02 0.03 0.05 0.077 0.1] [--seeds 3] [--markdown PATH]

Takes every labelled Car of the split as a prediction, moves it along its
viewing ray by a factor ``exp(sigma * N(0, 1))`` (a relative depth error
only: its projected centre, 2D box, dimensions and yaw stay exact), gives
it a random score and evaluates as mmdet3d's ``KittiMetric`` does
(``projects.MonoDGP.benchmarks.depth_error``). Prints a
markdown table of Car BEV / 3D AP40 moderate at IoU 0.5 and 0.7 per sigma
(mean over seeds): the depth precision a detector needs for a target AP.
A model's own error to compare with is the standard deviation of
``log(z_pred / z_gt)`` over its matched cars.
"""
import argparse
import os.path as osp
import sys

sys.path.insert(0, osp.dirname(osp.dirname(osp.dirname(osp.abspath(
    __file__)))))

from projects.MonoDGP.benchmarks.depth_error import (  # noqa: E402
    depth_error_ap, format_table)
from projects.MonoDGP.benchmarks.machine import (  # noqa: E402
    add_markdown_argument, markdown_header, write_markdown)
from projects.MonoDGP.monodgp.apis.cli import run_tool  # noqa: E402

DEFAULT_SIGMAS = (0.02, 0.03, 0.05, 0.077, 0.1)


def parse_args(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument(
        '--ann-file', default='data/demo_kitti/kitti_infos_val.pkl',
        help='the infos whose ground truth is scored')
    parser.add_argument(
        '--sigmas', type=float, nargs='+', default=list(DEFAULT_SIGMAS),
        help='relative depth errors (sd of log z), each > 0')
    add_markdown_argument(parser)
    parser.add_argument('--seeds', type=int, default=3,
                        help='random draws per error, averaged')
    args = parser.parse_args(argv)
    if min(args.sigmas) <= 0:
        # exact copies of yawed boxes are not always IoU 1 in mmdet3d's
        # rotated-IoU kernel (mmdet3d #2839), so sigma 0 would not give 100
        parser.error('--sigmas must be > 0')
    return args


def main(argv=None):
    args = parse_args(argv)
    if not osp.isfile(args.ann_file):
        raise FileNotFoundError(
            f'{args.ann_file}: no such info file (create the demo data with '
            'tools/dataset_converters/create_demo_data.py)')
    header = markdown_header('AP of ground truth with a depth error')
    table = depth_error_ap(args.ann_file, args.sigmas, args.seeds)
    report = (f'Car AP40 moderate of {args.ann_file} ground truth with a '
              f'relative depth error, mean of {args.seeds} draws:\n\n'
              + format_table(table))
    print(report)
    if args.markdown:
        write_markdown(args.markdown, header, report)


if __name__ == '__main__':
    sys.exit(run_tool(main))
