# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""INT8 post-training quantization of an exported MonoDGP graph.

ONNX Runtime's static quantization (``onnxruntime.quantization``, part of
the ``onnxruntime`` package of ``requirements/deploy.txt``) inserts
QuantizeLinear / DequantizeLinear pairs (the QDQ format) around the chosen
operators, with activation ranges measured on calibration images; ONNX
Runtime and OpenVINO both run the result, in int8 where the pairs say.

By default the backbone's convolutions are quantized (most of the
network's multiply-adds), weights per output channel; ``modules=None``
adds every other convolution (neck, input projections, region head,
depth predictor). The transformer's sampling locations, attention weights
and the depth arithmetic stay float32.
Calibration images come from the config's training split through its test
pipeline (no augmentation), so the evaluation split is not calibrated on.
"""
import copy
import os.path as osp
import tempfile
from typing import Dict, Iterable, List, Optional, Sequence, Tuple

import numpy as np

from ..errors import InputError
from .export_module import INPUT_NAMES
from .optional import require_package
from .runtime_detector import GraphFeeder

__all__ = ['DEFAULT_OP_TYPES', 'DEFAULT_MODULES', 'graph_input_shape',
           'calibration_dataset', 'calibration_inputs', 'quantized_nodes',
           'quantize_onnx']

#: Operators quantized by default.
DEFAULT_OP_TYPES = ('Conv', )
#: Top-level modules whose operators are quantized by default.
DEFAULT_MODULES = ('backbone', )


def _load_graph(model_file: str):
    """The ``onnx`` graph of ``model_file`` (without external weights)."""
    require_package('onnx', 'reading an exported graph')
    import onnx
    return onnx.load(model_file, load_external_data=False).graph


def graph_input_shape(model_file: str) -> Tuple[int, int]:
    """The (h, w) of the exported graph's ``img`` input."""
    graph = _load_graph(model_file)
    for value in graph.input:
        if value.name == INPUT_NAMES[0]:
            dims = value.type.tensor_type.shape.dim
            return tuple(int(d.dim_value) for d in dims[-2:])
    raise InputError(f'{model_file} has no {INPUT_NAMES[0]!r} input: not '
                     'a graph of tools/deployment/export_onnx.py')


def calibration_dataset(cfg, split: str = 'train'):
    """The config's ``split`` dataset (``train`` / ``val`` / ``test``)
    with the test pipeline.

    Dataset wrappers (``RepeatDataset``, ...) are unwrapped: calibration
    reads each image once.
    """
    from mmdet3d.registry import DATASETS
    key = f'{split}_dataloader'
    if key not in cfg:
        raise InputError(f'the config has no {key} to calibrate with')
    dataset_cfg = copy.deepcopy(cfg[key]['dataset'])
    while 'dataset' in dataset_cfg:
        dataset_cfg = dataset_cfg['dataset']
    dataset_cfg['pipeline'] = copy.deepcopy(
        cfg.test_dataloader.dataset.pipeline)
    dataset_cfg['test_mode'] = True
    return DATASETS.build(dataset_cfg)


def calibration_inputs(cfg, input_shape: Sequence[int], num_samples: int,
                       split: str = 'train') -> List[Dict[str, np.ndarray]]:
    """Graph inputs (batch 1) of ``num_samples`` images evenly spaced over
    the config's ``split``.

    Raises:
        InputError: If ``num_samples`` is not positive.
    """
    from mmengine.dataset import pseudo_collate
    if num_samples < 1:
        raise InputError(f'--calib-samples must be positive, got '
                         f'{num_samples}')
    dataset = calibration_dataset(cfg, split)
    feeder = GraphFeeder(cfg, input_shape)
    count = min(num_samples, len(dataset))
    indices = np.linspace(0, len(dataset) - 1, count).round().astype(int)
    return [feeder(pseudo_collate([dataset[int(i)]]))[0] for i in indices]


class _Feeds:
    """The calibration reader interface of ``onnxruntime.quantization``."""

    def __init__(self, feeds: Iterable[Dict[str, np.ndarray]]) -> None:
        self._feeds = iter(feeds)

    def get_next(self):
        return next(self._feeds, None)


def quantized_nodes(model_file: str, op_types: Sequence[str],
                    modules: Optional[Sequence[str]] = None) -> List[str]:
    """Names of the ``op_types`` nodes of ``model_file``, of the model's
    top-level ``modules`` (e.g. ``backbone``; None: all of them).

    Raises:
        InputError: If there is no such node.
    """
    graph = _load_graph(model_file)
    prefixes = tuple(f'/{m}/' for m in modules) if modules else ('', )
    names = [n.name for n in graph.node
             if n.op_type in op_types and n.name.startswith(prefixes)]
    if not names:
        found = sorted({n.name.split('/')[1] for n in graph.node
                        if n.name.count('/') > 1})
        raise InputError(
            f'{model_file} has no {"/".join(op_types)} node in '
            f'{" ".join(modules or ["the graph"])}; its modules: '
            f'{" ".join(found)}')
    return names


def quantize_onnx(model_file: str,
                  out_file: str,
                  feeds: Iterable[Dict[str, np.ndarray]],
                  op_types: Sequence[str] = DEFAULT_OP_TYPES,
                  modules: Optional[Sequence[str]] = DEFAULT_MODULES,
                  per_channel: bool = True,
                  reduce_range: bool = False) -> str:
    """Write the INT8 (QDQ) graph of ``model_file`` to ``out_file``.

    Args:
        model_file (str): A float32 graph of ``export_onnx``.
        out_file (str): Where the quantized graph goes.
        feeds (iterable[dict]): Calibration inputs by name
            (:func:`calibration_inputs`).
        op_types (sequence[str]): ONNX operator types to quantize.
        modules (sequence[str], optional): Top-level modules whose
            operators are quantized (None: the whole graph's).
        per_channel (bool): Weight scales per output channel.
        reduce_range (bool): 7-bit weights (for CPUs whose int8 dot product
            without VNNI can saturate).

    Returns:
        str: ``out_file``.
    """
    require_package('onnxruntime', 'INT8 quantization')
    from onnxruntime.quantization import QuantFormat, QuantType
    from onnxruntime.quantization import quantize_static
    from onnxruntime.quantization.shape_inference import quant_pre_process
    with tempfile.TemporaryDirectory() as tmp:
        # ONNX Runtime's basic graph optimisations first: the exporter
        # shares equal weights through Identity nodes, which the quantizer
        # would take for activations (quantized at run time, per tensor)
        optimized = osp.join(tmp, 'optimized.onnx')
        quant_pre_process(model_file, optimized, skip_symbolic_shape=True)
        quantize_static(
            optimized, out_file, _Feeds(feeds),
            quant_format=QuantFormat.QDQ,
            op_types_to_quantize=list(op_types),
            nodes_to_quantize=quantized_nodes(optimized, op_types, modules),
            per_channel=per_channel,
            reduce_range=reduce_range,
            activation_type=QuantType.QUInt8,
            weight_type=QuantType.QInt8)
    return out_file
