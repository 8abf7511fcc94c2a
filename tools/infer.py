# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Detect 3D objects in one image with a MonoDGP checkpoint.

    python tools/infer.py IMAGE --calib CALIB --config CONFIG \
        --checkpoint CKPT --out-dir DIR [--score-thr T] [--device cpu] \
        [--trust-checkpoint] [--cfg-options model.backbone.depth=18 ...]
        [--fuse-conv-bn]
        [--backend torch|onnxruntime|openvino|openvino-bf16] [--threads N]
    python tools/infer.py IMAGE --calib-matrix FX 0 CX 0 FY CY 0 0 1 ...

CALIB is a KITTI calib file (its ``P2`` line) or a text file with a 3x3 or
3x4 intrinsic matrix (9 or 12 numbers); ``--calib-matrix`` gives the numbers
on the command line instead. Writes into DIR:

- ``{stem}.txt``: KITTI result lines of the config's scoring protocol
  (empty if nothing is detected): the official result file,
  ``Class 0.0 0 alpha x1 y1 x2 y2 h w l x y z ry score`` with the
  network's alpha and 2D box, for ``MonoDGPKittiMetric`` (the MonoDGP
  configs); ``Class -1 -1 ...`` with ``alpha = ry - atan2(x, z)`` and the
  2D box clipped to the image for ``protocol='mmdet3d'`` and other
  metrics;
- ``{stem}_3d.png``: the image with the projected 3D boxes and scores;
- ``{stem}_bev.png``: the boxes seen from above (15 px per metre).

``--score-thr T`` keeps the detections whose class probability is at least
T (the model's own threshold, ``model.test_cfg.score_thr``: the official
0.2 unless the config says otherwise), as ``tools/test.py --score-thr``.
The score written and drawn is the official ranking score, class
probability x exp(-log sigma) of the depth, which can exceed 1.

``--backend onnxruntime|openvino`` runs a graph of
``tools/deployment/export_onnx.py`` instead (``--checkpoint`` is then the
``.onnx``, exported from CONFIG at its input size; the packages of
``requirements/deploy.txt``); the config's pipeline and preprocessor make
the input and a numpy function decodes, so the files are those of the
torch model (``openvino-bf16``: the graph in OpenVINO's bfloat16).
``--cfg-options model.inference_precision=bf16`` runs the torch model in
bfloat16 (see ``projects/MonoDGP/monodgp/precision.py``).

The checkpoint must give every weight of the config's model. Bad input (a
calib that cannot be a camera, a bad image, a missing, unsafe or foreign
checkpoint) ends with one line and exit status 2 (``--debug``: traceback).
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


def parse_args(argv=None) -> argparse.Namespace:
    """Parse the command line.

    Args:
        argv (list[str], optional): Arguments; defaults to ``sys.argv``.

    Returns:
        argparse.Namespace: Parsed arguments.
    """
    from projects.MonoDGP.monodgp.apis.cli import add_debug_argument
    from projects.MonoDGP.monodgp.deployment.runtimes import BACKENDS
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
                        help='checkpoint file (.onnx for --backend '
                        'onnxruntime / openvino)')
    parser.add_argument('--backend', default='torch',
                        choices=('torch', ) + BACKENDS,
                        help='what runs the network (default: torch)')
    parser.add_argument('--threads', type=int, default=None,
                        help='threads of the onnxruntime / openvino '
                        'session (default: the runtime\'s)')
    parser.add_argument('--out-dir', required=True, help='output folder')
    parser.add_argument(
        '--score-thr', type=float, default=None,
        help='keep detections with a class probability >= this (default: '
        'the model\'s own threshold, officially 0.2)')
    parser.add_argument('--device', default='cpu', help='torch device')
    parser.add_argument(
        '--fuse-conv-bn', action='store_true',
        help='torch backend: fold batch norms into their convolutions '
        '(faster, same outputs up to float rounding)')
    parser.add_argument(
        '--trust-checkpoint', action='store_true',
        help='read the checkpoint with the full pickle (runs its code): '
        'only for files you trust')
    parser.add_argument('--cfg-options', nargs='+', action=DictAction,
                        help='override config keys, e.g. '
                        'model.backbone.depth=18')
    add_debug_argument(parser)
    return parser.parse_args(argv)


def main(argv=None) -> dict:
    """Run the tool.

    Args:
        argv (list[str], optional): Arguments; defaults to ``sys.argv``.

    Returns:
        dict: What :func:`infer_and_save` returns.
    """
    args = parse_args(argv)
    from projects.MonoDGP.monodgp.apis import (infer_and_save, init_model,
                                               init_runtime_model,
                                               load_cam2img, read_image)
    cam2img = load_cam2img(args.calib, args.calib_matrix)
    read_image(args.image)  # fail before building the model
    if args.backend == 'torch':
        model = init_model(args.config, args.checkpoint, args.device,
                           args.cfg_options, args.score_thr,
                           args.trust_checkpoint)
        if args.fuse_conv_bn:
            from mmcv.cnn import fuse_conv_bn
            fuse_conv_bn(model)
    else:
        model = init_runtime_model(args.config, args.checkpoint,
                                   args.backend, args.cfg_options,
                                   args.score_thr, args.threads)
    out = infer_and_save(model, args.image, cam2img, args.out_dir,
                         args.calib or '--calib-matrix')
    print(f'{len(out["lines"])} detection(s) in {args.image}')
    for key in ('txt', 'image', 'bev'):
        print(f'{key}: {out[key]}')
    return out


if __name__ == '__main__':
    from projects.MonoDGP.monodgp.apis.cli import run_tool
    sys.exit(run_tool(main))
