# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Create the synthetic KITTI-format demo dataset (no download needed).

Example (from the repository root, nothing needs to be installed)::

    python tools/dataset_converters/create_demo_data.py \\
        --out-dir data/demo_kitti

renders ``--num-train`` + ``--num-val`` labelled frames into
``training/`` plus a small unlabelled ``testing/`` split, writes
``ImageSets/*.txt`` and, unless ``--no-convert`` is given, converts the
folder to mmdet3d info files with the MonoDGP KITTI converter.
"""
import argparse
import multiprocessing
import sys
import time
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[2]
if str(REPO_ROOT) not in sys.path:
    sys.path.insert(0, str(REPO_ROOT))

from projects.MonoDGP.demo import synthetic_kitti  # noqa: E402

MAX_DEFAULT_WORKERS = 8
EXIT_CONVERTER_MISSING = 2


def default_workers() -> int:
    """Number of worker processes used when ``--workers`` is not given."""
    return max(1, min(multiprocessing.cpu_count(), MAX_DEFAULT_WORKERS))


def parse_args(argv=None) -> argparse.Namespace:
    """Parses the command line.

    Args:
        argv: Argument list; ``sys.argv[1:]`` when None.

    Returns:
        argparse.Namespace: Parsed arguments.
    """
    parser = argparse.ArgumentParser(
        description='Render a deterministic synthetic KITTI-format dataset.')
    parser.add_argument('--out-dir', default='data/demo_kitti',
                        help='output root (default: data/demo_kitti)')
    parser.add_argument('--num-train', type=int, default=200,
                        help='frames in ImageSets/train.txt')
    parser.add_argument('--num-val', type=int, default=50,
                        help='frames in ImageSets/val.txt')
    parser.add_argument('--num-test', type=int,
                        default=synthetic_kitti.DEFAULT_NUM_TEST,
                        help='unlabelled frames under testing/')
    parser.add_argument('--seed', type=int, default=0, help='dataset seed')
    parser.add_argument('--workers', type=int, default=default_workers(),
                        help='worker processes (output does not depend on '
                        'it)')
    parser.add_argument('--no-convert', action='store_true',
                        help='only render; skip the mmdet3d info conversion')
    args = parser.parse_args(argv)
    for name in ('num_train', 'num_val', 'num_test', 'seed'):
        if getattr(args, name) < 0:
            parser.error('--%s must be >= 0' % name.replace('_', '-'))
    return args


def convert(out_dir, workers: int = 1) -> bool:
    """Converts the rendered folder to mmdet3d info files.

    Args:
        out_dir: Dataset root written by ``create_synthetic_kitti``; the
            info files are written there too.
        workers: Worker count passed to the converter.

    Returns:
        bool: True once the info files are written, False if the MonoDGP
        KITTI converter could not be imported.
    """
    try:
        from projects.MonoDGP.monodgp.converters.kitti_mono import \
            create_kitti_mono_infos
    except ImportError as exc:
        print('[create_demo_data] The frames were written to %s, but the '
              'MonoDGP KITTI converter could not be imported (%s: %s).\n'
              '  It lives in projects/MonoDGP/monodgp/converters/'
              'kitti_mono.py; once it imports, rerun this command or run\n'
              '  python tools/create_data.py kitti --root-path %s '
              '--out-dir %s --extra-tag kitti\n'
              '  Use --no-convert to only render the images.' %
              (out_dir, type(exc).__name__, exc, out_dir, out_dir),
              file=sys.stderr)
        return False
    create_kitti_mono_infos(
        str(out_dir), str(out_dir), pkl_prefix='kitti', workers=workers)
    return True


def main(argv=None) -> int:
    """Entry point.

    Args:
        argv: Argument list; ``sys.argv[1:]`` when None.

    Returns:
        int: Process exit status.
    """
    args = parse_args(argv)
    start = time.perf_counter()
    summary = synthetic_kitti.create_synthetic_kitti(
        args.out_dir, num_train=args.num_train, num_val=args.num_val,
        num_test=args.num_test, seed=args.seed, workers=args.workers)
    elapsed = time.perf_counter() - start
    frames = args.num_train + args.num_val + args.num_test
    print('[create_demo_data] rendered %d frames into %s in %.1f s '
          '(%d workers); objects: %s' %
          (frames, args.out_dir, elapsed, args.workers, summary['objects']))
    if args.no_convert:
        return 0
    if not convert(args.out_dir, workers=args.workers):
        return EXIT_CONVERTER_MISSING
    print('[create_demo_data] wrote mmdet3d infos to %s' % args.out_dir)
    return 0


if __name__ == '__main__':
    sys.exit(main())
