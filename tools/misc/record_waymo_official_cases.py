# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Record the official Waymo op's outputs on the test probe sets.

    python tools/misc/record_waymo_official_cases.py --waymo-venv-python PATH
        [--out-dir tests/data/waymo]

Writes ``official_op_cases.npz`` (inputs) and ``official_op_cases.json``
(the op's AP / APH), which
``tests/test_evaluation/test_waymo_detection_eval.py`` checks the CPU metric
against without TensorFlow. See
``projects/MonoDGP/monodgp/evaluation/waymo_official_cases.py``.
"""
import argparse
import os.path as osp
import sys

sys.path.insert(0, osp.dirname(osp.dirname(osp.dirname(osp.abspath(
    __file__)))))


def parse_args(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--waymo-venv-python', required=True,
                        help='python of a venv with waymo-open-dataset')
    parser.add_argument('--out-dir', default='tests/data/waymo')
    return parser.parse_args(argv)


def main(argv=None):
    args = parse_args(argv)
    from projects.MonoDGP.monodgp.evaluation.waymo_official_cases import \
        record_official_cases
    outputs = record_official_cases(
        osp.join(args.out_dir, 'official_op_cases.npz'),
        osp.join(args.out_dir, 'official_op_cases.json'),
        args.waymo_venv_python)
    for name, metrics in outputs.items():
        print(f'{name}: {len(metrics)} metrics, Vehicle/L1 AP3D '
              f'{metrics["Vehicle/L1 AP3D"]:.6f}')


if __name__ == '__main__':
    main()
