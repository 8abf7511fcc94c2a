# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Create mmdet3d 1.4 (v2) info files for monocular KITTI.

Unlike mmdet3d's ``tools/create_data.py kitti``, no velodyne files, reduced
point clouds or GT database are needed or written. Run from anywhere, e.g.
from the repository root::

    python tools/create_data.py kitti --root-path ./data/kitti \\
        --out-dir ./data/kitti --extra-tag kitti

It writes ``{extra_tag}_infos_{train,val,trainval,test}.pkl`` to
``--out-dir``; see ``projects/MonoDGP/monodgp/converters/kitti_mono.py``.
"""
import argparse
import os.path as osp
import sys

REPO_ROOT = osp.dirname(osp.dirname(osp.abspath(__file__)))
sys.path.insert(0, REPO_ROOT)

from projects.MonoDGP.monodgp.converters import \
    kitti_mono as converter  # noqa: E402


def parse_args(argv=None):
    """Parse the command line (argument names follow mmdet3d's tool).

    Args:
        argv (list[str], optional): Arguments; defaults to ``sys.argv[1:]``.

    Returns:
        argparse.Namespace: The parsed arguments.
    """
    parser = argparse.ArgumentParser(description='Data converter arg parser')
    parser.add_argument(
        'dataset',
        metavar='kitti',
        choices=['kitti'],
        help='name of the dataset (only kitti is supported)')
    parser.add_argument(
        '--root-path',
        type=str,
        default='./data/kitti',
        help='specify the root path of dataset')
    parser.add_argument(
        '--out-dir',
        type=str,
        default='./data/kitti',
        required=False,
        help='output directory of the info pkl files')
    parser.add_argument(
        '--extra-tag', type=str, default='kitti',
        help='prefix of the info files (<tag>_infos_train.pkl, ...)')
    parser.add_argument(
        '--workers', type=int, default=4, help='number of threads to be used')
    parser.add_argument(
        '--debug', action='store_true',
        help='show the traceback of an input error instead of one line')
    return parser.parse_args(argv)


def main(argv=None):
    """Entry point of the command line tool.

    Args:
        argv (list[str], optional): Arguments; defaults to ``sys.argv[1:]``.
    """
    args = parse_args(argv)
    return converter.create_kitti_mono_infos(
        root_path=args.root_path,
        out_dir=args.out_dir,
        pkl_prefix=args.extra_tag,
        workers=args.workers)


if __name__ == '__main__':
    from projects.MonoDGP.monodgp.apis.cli import run_tool
    sys.exit(run_tool(main))
