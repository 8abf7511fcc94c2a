# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Quantize an exported MonoDGP graph to INT8 (post-training, static).

    python tools/deployment/quantize_onnx.py CONFIG MODEL.onnx OUT.onnx
        [--calib-samples 32] [--calib-split train]
        [--modules backbone ...] [--op-types Conv ...] [--reduce-range]
        [--cfg-options k=v ...] [--debug]

MODEL.onnx is a graph of ``tools/deployment/export_onnx.py`` and CONFIG the
config it was exported from. Activation ranges are measured on
``--calib-samples`` images of the config's ``--calib-split`` (default: the
training split, through the test pipeline). ``--modules`` names the
model's top-level modules whose ``--op-types`` operators are quantized
(default: the backbone's convolutions; ``all`` for the whole graph). The
result runs where the float graph does (``tools/infer.py`` and
``tools/test.py --backend onnxruntime|openvino``); ``tools/test.py``
measures what it costs in accuracy. See
``projects.MonoDGP.monodgp.deployment.quantization``. Needs the optional
packages of ``requirements/deploy.txt``.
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
    from projects.MonoDGP.monodgp.deployment.quantization import (
        DEFAULT_MODULES, DEFAULT_OP_TYPES)
    parser = argparse.ArgumentParser(
        description='Quantize an exported MonoDGP graph to INT8')
    parser.add_argument('config', help='the config the graph was exported '
                        'from')
    parser.add_argument('model', help='exported float32 .onnx')
    parser.add_argument('out', help='output .onnx file')
    parser.add_argument('--calib-samples', type=int, default=32,
                        help='calibration images')
    parser.add_argument('--calib-split', default='train',
                        choices=('train', 'val', 'test'),
                        help='dataset split of the calibration images')
    parser.add_argument('--modules', nargs='+',
                        default=list(DEFAULT_MODULES),
                        help='top-level modules to quantize, or all')
    parser.add_argument('--op-types', nargs='+',
                        default=list(DEFAULT_OP_TYPES),
                        help='ONNX operator types to quantize')
    parser.add_argument('--reduce-range', action='store_true',
                        help='7-bit weights (int8 without VNNI can '
                        'saturate)')
    parser.add_argument('--cfg-options', nargs='+', action=DictAction,
                        help='override config keys')
    add_debug_argument(parser)
    return parser.parse_args(argv)


def main(argv=None) -> dict:
    """Run the tool; returns the output path and the quantized nodes."""
    args = parse_args(argv)
    from projects.MonoDGP.monodgp.apis import load_config
    from projects.MonoDGP.monodgp.deployment.quantization import (
        calibration_inputs, graph_input_shape, quantize_onnx,
        quantized_nodes)
    if not osp.isfile(args.model):
        raise FileNotFoundError(f'Exported model {args.model!r} does not '
                                'exist')
    cfg = load_config(args.config, args.cfg_options)
    modules = None if args.modules == ['all'] else args.modules
    nodes = quantized_nodes(args.model, args.op_types, modules)
    feeds = calibration_inputs(cfg, graph_input_shape(args.model),
                               args.calib_samples, args.calib_split)
    path = quantize_onnx(args.model, args.out, feeds, args.op_types, modules,
                         reduce_range=args.reduce_range)
    print(f'quantized {len(nodes)} {"/".join(args.op_types)} node(s) of '
          f'{" ".join(args.modules)} with {len(feeds)} calibration '
          f'image(s) of the {args.calib_split} split: {path}')
    return dict(path=path, nodes=nodes, calib_samples=len(feeds))


if __name__ == '__main__':
    from projects.MonoDGP.monodgp.apis.cli import run_tool
    sys.exit(run_tool(main))
