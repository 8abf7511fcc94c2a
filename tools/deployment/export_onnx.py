# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Export a MonoDGP checkpoint to ONNX for inference.

    python tools/deployment/export_onnx.py CONFIG CKPT OUT.onnx
        [--shape H W] [--opset 17] [--verify] [--trust-checkpoint]
        [--cfg-options k=v ...] [--debug]

The graph takes ``img`` (1, 3, H, W) (the normalised network input, as the
config's data preprocessor makes it), ``cam2img`` (1, 4, 4) (the original
image's intrinsics) and ``original_height`` (1, ) (original pixels per
normalised input height, ``GeometryErrorCoder.original_height``: from the
packed ``trans_mat``, or the image height in the official mapping), and
gives the raw outputs of the last 3D decoder layer: ``cls_scores``
(class logits), ``box6d``, ``size_3d``, ``heading`` and ``depth`` (depth in
metres, log sigma). Deformable attention is exported through ONNX's
``GridSample`` (opset >= 16). The top-k and box decoding are the numpy
function ``projects.MonoDGP.monodgp.deployment.decode_detections``;
``tools/infer.py --backend onnxruntime|openvino --checkpoint OUT.onnx``
runs the whole inference with the graph.

``--shape`` defaults to the config's test-pipeline size and must be a
multiple of the data preprocessor's ``pad_size_divisor`` (64). ``--verify``
runs the graph in ONNX Runtime on a random input and prints the largest
difference of every output from PyTorch. Needs the optional packages of
``requirements/deploy.txt`` for ``--verify`` only.
"""
import argparse
import os.path as osp
import sys

sys.path.insert(0, osp.dirname(osp.dirname(osp.dirname(osp.abspath(
    __file__)))))

from mmengine.config import DictAction  # noqa: E402


def parse_args(argv=None) -> argparse.Namespace:
    """Parse the command line."""
    from projects.MonoDGP.monodgp.apis.cli import add_debug_argument
    from projects.MonoDGP.monodgp.deployment import DEFAULT_OPSET
    parser = argparse.ArgumentParser(
        description='Export MonoDGP to ONNX for inference')
    parser.add_argument('config', help='model config')
    parser.add_argument('checkpoint', help='checkpoint file')
    parser.add_argument('out', help='output .onnx file')
    parser.add_argument('--shape', type=int, nargs=2, metavar=('H', 'W'),
                        help='network input (default: the config\'s)')
    parser.add_argument('--opset', type=int, default=DEFAULT_OPSET,
                        help='ONNX opset (>= 16)')
    parser.add_argument('--verify', action='store_true',
                        help='compare ONNX Runtime with PyTorch')
    parser.add_argument(
        '--trust-checkpoint', action='store_true',
        help='read the checkpoint with the full pickle (runs its code): '
        'only for files you trust')
    parser.add_argument('--cfg-options', nargs='+', action=DictAction,
                        help='override config keys')
    add_debug_argument(parser)
    return parser.parse_args(argv)


def main(argv=None) -> dict:
    """Run the tool; returns the output path and, with ``--verify``, the
    largest absolute difference of every output."""
    args = parse_args(argv)
    from projects.MonoDGP.monodgp.apis import init_model
    from projects.MonoDGP.monodgp.deployment import (config_input_shape,
                                                     export_onnx,
                                                     verify_onnx)
    model = init_model(args.config, args.checkpoint, 'cpu', args.cfg_options,
                       trust_checkpoint=args.trust_checkpoint)
    shape = tuple(args.shape or config_input_shape(model.cfg))
    path = export_onnx(model, args.out, shape, args.opset)
    print(f'exported {path} (input {shape[0]}x{shape[1]}, opset '
          f'{args.opset})')
    result = dict(path=path, shape=shape)
    if args.verify:
        result['max_abs_diff'] = verify_onnx(model, path, shape)
        for name, diff in result['max_abs_diff'].items():
            print(f'{name}: max |onnxruntime - torch| = {diff:.3e}')
    return result


if __name__ == '__main__':
    from projects.MonoDGP.monodgp.apis.cli import run_tool
    sys.exit(run_tool(main))
