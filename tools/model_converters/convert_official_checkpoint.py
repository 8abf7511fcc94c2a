# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Convert an official MonoDGP checkpoint to an mmengine checkpoint.

Usage (from anywhere)::

    python tools/model_converters/convert_official_checkpoint.py \\
        checkpoint_best.pth work_dirs/monodgp_official.pth

The output ``{'meta': ..., 'state_dict': ...}`` loads with
``mmengine.runner.load_checkpoint(model, OUT, strict=True)`` (or
``load_from=OUT`` in a config). The key rules, dropped keys and the class
reordering are documented in
``projects/MonoDGP/monodgp/official_checkpoint.py``.
"""
import argparse
import os.path as osp
import sys

REPO_ROOT = osp.dirname(osp.dirname(osp.dirname(osp.abspath(__file__))))
sys.path.insert(0, REPO_ROOT)

from projects.MonoDGP.monodgp import \
    official_checkpoint as converter  # noqa: E402


def parse_args(argv=None):
    """Parse the command line.

    Args:
        argv (list[str], optional): Arguments; defaults to ``sys.argv[1:]``.

    Returns:
        argparse.Namespace: The parsed arguments.
    """
    parser = argparse.ArgumentParser(
        description='Convert an official MonoDGP checkpoint (PuFanqi23/'
        'MonoDGP) to an mmengine checkpoint of the plugin model')
    parser.add_argument('src', metavar='IN', help='official checkpoint')
    parser.add_argument('dst', metavar='OUT', help='output checkpoint')
    parser.add_argument(
        '--config',
        default=osp.join(REPO_ROOT, 'projects', 'MonoDGP', 'configs',
                         '_base_', 'monodgp_r50.py'),
        help='plugin config whose model gives the target keys (default: '
        'the official architecture, %(default)s)')
    parser.add_argument(
        '--trust-checkpoint', action='store_true',
        help='read IN with the full pickle (runs its code): only for files '
        'you trust')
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
    meta = converter.convert_checkpoint(args.src, args.dst, args.config,
                                        args.trust_checkpoint)
    print(f'wrote {args.dst} (official epoch {meta["official_epoch"]}, '
          f'{len(meta["dropped_official_keys"])} dead or duplicate official '
          f'keys dropped)')


if __name__ == '__main__':
    from projects.MonoDGP.monodgp.apis.cli import run_tool
    sys.exit(run_tool(main))
