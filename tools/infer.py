# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Detect 3D objects in one image with a MonoDGP checkpoint.

    python tools/infer.py IMAGE --calib CALIB --config CONFIG \
        --checkpoint CKPT --out-dir DIR [--score-thr 0.2] [--device cpu] \
        [--cfg-options model.backbone.depth=18 ...]
    python tools/infer.py IMAGE --calib-matrix FX 0 CX 0 FY CY 0 0 1 ...

CALIB is a KITTI calib file (its ``P2`` line) or a text file with a 3x3 or
3x4 intrinsic matrix (9 or 12 numbers); ``--calib-matrix`` gives the numbers
on the command line instead. Writes into DIR:

- ``{stem}.txt``: KITTI result lines
  ``Class -1 -1 alpha x1 y1 x2 y2 h w l x y z ry score`` (empty if nothing
  is detected);
- ``{stem}_3d.png``: the image with the projected 3D boxes and scores;
- ``{stem}_bev.png``: the boxes seen from above (15 px per metre).

Exit status 2 for a bad calib, a bad image or a missing checkpoint.
"""
import argparse
import os
import os.path as osp
import sys

REPO_ROOT = osp.dirname(osp.dirname(osp.abspath(__file__)))
sys.path.insert(0, REPO_ROOT)
os.environ.setdefault('MPLBACKEND', 'Agg')  # headless: no window

from mmengine.config import DictAction  # noqa: E402

DEFAULT_CONFIG = osp.join(REPO_ROOT, 'projects', 'MonoDGP', 'configs',
                          'monodgp_kitti.py')
EXIT_BAD_INPUT = 2


def parse_args(argv=None) -> argparse.Namespace:
    """Parse the command line.

    Args:
        argv (list[str], optional): Arguments; defaults to ``sys.argv``.

    Returns:
        argparse.Namespace: Parsed arguments.
    """
    parser = argparse.ArgumentParser(
        description='MonoDGP inference on one image')
    parser.add_argument('image', help='image file')
    calib = parser.add_mutually_exclusive_group(required=True)
    calib.add_argument(
        '--calib', help='KITTI calib file (P2) or a 3x3 / 3x4 matrix file')
    calib.add_argument(
        '--calib-matrix', type=float, nargs='+', metavar='V',
        help='9 (3x3) or 12 (3x4) intrinsic numbers, row by row')
    parser.add_argument('--config', default=DEFAULT_CONFIG,
                        help='model config (default: the repository\'s '
                        'projects/MonoDGP/configs/monodgp_kitti.py)')
    parser.add_argument('--checkpoint', required=True,
                        help='checkpoint file')
    parser.add_argument('--out-dir', required=True, help='output folder')
    parser.add_argument(
        '--score-thr', type=float, default=0.2,
        help='class-probability threshold, as the official (default 0.2)')
    parser.add_argument('--device', default='cpu', help='torch device')
    parser.add_argument('--cfg-options', nargs='+', action=DictAction,
                        help='override config keys, e.g. '
                        'model.backbone.depth=18')
    return parser.parse_args(argv)


def main(argv=None) -> int:
    """Run the tool.

    Args:
        argv (list[str], optional): Arguments; defaults to ``sys.argv``.

    Returns:
        int: Exit status.
    """
    args = parse_args(argv)
    from projects.MonoDGP.monodgp.apis import (CalibError, ImageLoadError,
                                               infer_and_save, init_model,
                                               load_cam2img, read_image)
    try:
        cam2img = load_cam2img(args.calib, args.calib_matrix)
        read_image(args.image)  # fail before building the model
        if not osp.isfile(args.checkpoint):
            raise FileNotFoundError(
                f'Checkpoint {args.checkpoint!r} does not exist')
        model = init_model(args.config, args.checkpoint, args.device,
                           args.cfg_options, args.score_thr)
        out = infer_and_save(model, args.image, cam2img, args.out_dir)
    except (CalibError, ImageLoadError, FileNotFoundError) as err:
        print(f'error: {err}', file=sys.stderr)
        return EXIT_BAD_INPUT
    print(f'{len(out["lines"])} detection(s) in {args.image}')
    for key in ('txt', 'image', 'bev'):
        print(f'{key}: {out[key]}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
