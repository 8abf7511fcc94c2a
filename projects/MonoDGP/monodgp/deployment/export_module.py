# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""MonoDGP as a function of tensors, and its ONNX export.

:class:`MonoDGPTensorModule` wraps a :class:`MonoDGP` so that its inputs
are the normalised image, the original camera matrix and the original
pixels per normalised input height (no data samples) and its outputs are
the raw predictions of the last 3D decoder layer, the same tensors as
``model._forward``:

======================  ==========================  ====================
name                    shape                       meaning
======================  ==========================  ====================
``img`` (in)            (bs, 3, H, W) float32       normalised network
                                                    input (the config's
                                                    data preprocessor)
``cam2img`` (in)        (bs, 4, 4) float32          original intrinsics
``original_height``     (bs, ) float32              original pixels per
(in)                                                normalised input
                                                    height (see below)
``cls_scores`` (out)    (bs, num_queries, classes)  class logits
``box6d`` (out)         (bs, num_queries, 6)        (cx3d, cy3d, l, r, t,
                                                    b) normalised by the
                                                    input size
``size_3d`` (out)       (bs, num_queries, 3)        (h, w, l) in metres
``heading`` (out)       (bs, num_queries, 24)       bin logits, residuals
``depth`` (out)         (bs, num_queries, 2)        (depth m, log sigma)
======================  ==========================  ====================

``original_height`` is the sample's ``GeometryErrorCoder.original_height`` (the
scale of the geometric depth ``f * H / h``: from its packed ``trans_mat``, or
the original image height in the official mapping), so the graph holds no
image-to-network mapping; the decoding (``decode.py``) maps boxes with the
coder itself.

:func:`export_onnx` traces it with deformable attention on mmcv's
``'grid_sample'`` sampler (one ``grid_sample`` per level), which ONNX has as
a standard operator (``GridSample``, opset 16+), so ONNX Runtime and
OpenVINO run the graph without custom ops.
The top-k and box decoding stay outside the graph: ``decode.py``.
"""
import inspect
import os
import os.path as osp
import warnings
from typing import Dict, Sequence, Tuple

import torch
from mmdet3d.structures import Det3DDataSample
from torch import Tensor, nn

from ..errors import InputError
from ..layers import use_cpu_sampler
from ..precision import FP32
from .optional import require_package

__all__ = ['MonoDGPTensorModule', 'export_onnx', 'example_inputs',
           'config_input_shape', 'check_export_shape', 'INPUT_NAMES',
           'OUTPUT_NAMES', 'DEFAULT_OPSET', 'ExportShapeError']

#: The TorchScript exporter: torch 2.5 added the ``dynamo`` switch, 2.9 made
#: the dynamo exporter the default; before 2.5 TorchScript is the only one.
TORCHSCRIPT_EXPORTER = dict(dynamo=False) if 'dynamo' in inspect.signature(
    torch.onnx.export).parameters else {}

INPUT_NAMES = ('img', 'cam2img', 'original_height')
OUTPUT_NAMES = ('cls_scores', 'box6d', 'size_3d', 'heading', 'depth')
#: ONNX opset: GridSample needs 16; LayerNormalization is a single op
#: from 17 on.
DEFAULT_OPSET = 17
#: Sampler that traces to standard ops (one GridSample per level).
EXPORT_SAMPLER = 'grid_sample'
#: KITTI P2 of the 1242x375 camera and that image's height (its original
#: pixels per input height in the official mapping): the example camera of
#: the trace (its values do not enter the graph's structure).
EXAMPLE_CAM2IMG = ((721.5377, 0.0, 609.5593, 44.85728),
                   (0.0, 721.5377, 172.854, 0.2163791),
                   (0.0, 0.0, 1.0, 0.002745884), (0.0, 0.0, 0.0, 1.0))
EXAMPLE_ORIGINAL_HEIGHT = 375.0


#: Test-pipeline step whose ``input_size`` (w, h) is the network input.
RESIZE_STEP = 'MonoDGPAffineResize'


class ExportShapeError(InputError, ValueError):
    """An input size the fixed-size graph cannot take."""


def config_input_shape(cfg) -> Tuple[int, int]:
    """Network input (h, w) of a config's test pipeline.

    Raises:
        ExportShapeError: If the pipeline has no ``MonoDGPAffineResize``.
    """
    pipeline = cfg.get('test_dataloader', {}).get('dataset', {}).get(
        'pipeline') or cfg.get('test_pipeline') or []
    for step in pipeline:
        if step.get('type') == RESIZE_STEP:
            width, height = step['input_size']
            return int(height), int(width)
    raise ExportShapeError(f'the config\'s test pipeline has no {RESIZE_STEP}'
                           ': give the input size (--shape H W)')


def check_export_shape(model: nn.Module, input_shape: Sequence[int]) -> None:
    """Refuse a size that the data preprocessor would pad.

    The graph has no padding mask input: its masks are those of an
    unpadded input, so the input must be a multiple of the preprocessor's
    ``pad_size_divisor`` (64 for the MonoDGP configs).

    Raises:
        ExportShapeError: If it is not.
    """
    divisor = getattr(model.data_preprocessor, 'pad_size_divisor', 1) or 1
    if any(int(v) % divisor for v in input_shape):
        raise ExportShapeError(
            f'input {input_shape[0]}x{input_shape[1]} (h x w) is not a '
            f'multiple of the data preprocessor\'s pad_size_divisor '
            f'({divisor}); export a size that is (e.g. 384 1280)')


class MonoDGPTensorModule(nn.Module):
    """A MonoDGP model as ``(img, cam2img, original_height) -> raw
    outputs``.

    Args:
        model (MonoDGP): The detector, in eval mode.
        input_shape (tuple[int]): Network input (H, W); the graph is fixed
            to it (no padding).
    """

    def __init__(self, model: nn.Module, input_shape: Tuple[int, int]):
        super().__init__()
        self.model = model
        self.input_shape = tuple(int(v) for v in input_shape)

    def _samples(self, batch: int) -> list:
        """Data samples with the metainfo the transformer stages read."""
        samples = []
        for _ in range(batch):
            sample = Det3DDataSample()
            sample.set_metainfo(
                dict(
                    img_shape=self.input_shape,
                    batch_input_shape=self.input_shape,
                    pad_shape=self.input_shape))
            samples.append(sample)
        return samples

    def forward(self, img: Tensor, cam2img: Tensor,
                original_height: Tensor) -> Tuple[Tensor, ...]:
        """Raw outputs of the last 3D decoder layer.

        Args:
            img (Tensor): (bs, 3, H, W), normalised.
            cam2img (Tensor): (bs, 4, 4) original intrinsics.
            original_height (Tensor): (bs, ) original pixels per
                normalised input height
                (``GeometryErrorCoder.original_height`` of the sample).

        Returns:
            tuple[Tensor]: ``cls_scores``, ``box6d``, ``size_3d``,
            ``heading``, ``depth`` (see the module docstring).
        """
        model = self.model
        head = model.bbox_head
        head_inputs = model.forward_features(img, self._samples(len(img)))
        focal = cam2img[:, 0, 0]
        # every layer (each has its own branches); the graph keeps only
        # what the last one's outputs need
        outs = head.forward_with_camera(
            head_inputs['hidden_states'], head_inputs['references'], focal,
            original_height, weighted_depth=head_inputs['weighted_depth'])
        return tuple(outs[name][-1] for name in OUTPUT_NAMES)


def example_inputs(input_shape: Sequence[int], batch: int = 1,
                   seed: int = 0) -> Dict[str, Tensor]:
    """Random normalised image and the KITTI camera, as graph inputs."""
    gen = torch.Generator().manual_seed(seed)
    return dict(
        img=torch.randn(batch, 3, *input_shape, generator=gen),
        cam2img=torch.tensor([EXAMPLE_CAM2IMG] * batch),
        original_height=torch.tensor([EXAMPLE_ORIGINAL_HEIGHT] * batch))


def export_onnx(model: nn.Module, path: str,
                input_shape: Sequence[int],
                opset: int = DEFAULT_OPSET,
                batch: int = 1) -> str:
    """Export a MonoDGP model to ONNX for inference.

    The model is exported in float32 (``inference_precision`` is set to
    ``'fp32'`` for the trace) with every deformable attention on the
    ``'grid_sample'`` sampler (``GridSample``); the model is left as it
    was.

    Args:
        model (MonoDGP): The detector (put in eval mode).
        path (str): Output ``.onnx`` file.
        input_shape (Sequence[int]): Network input (H, W), the config's
            test-pipeline size.
        opset (int): ONNX opset, at least 16 (``GridSample``).
        batch (int): Batch size of the graph.

    Returns:
        str: ``path``.
    """
    if opset < 16:
        raise ValueError(f'opset must be >= 16 (GridSample), got {opset}')
    check_export_shape(model, input_shape)
    # torch's exporter writes the graph with the onnx package
    require_package('onnx', 'ONNX export')
    model.eval()
    module = MonoDGPTensorModule(model, input_shape).eval()
    inputs = example_inputs(input_shape, batch)
    os.makedirs(osp.dirname(osp.abspath(path)), exist_ok=True)
    precision = model.inference_precision
    model.inference_precision = FP32
    try:
        with use_cpu_sampler(model, EXPORT_SAMPLER), torch.no_grad(), \
                warnings.catch_warnings():
            # shapes become constants of the fixed-size graph
            warnings.simplefilter('ignore', torch.jit.TracerWarning)
            torch.onnx.export(
                module, tuple(inputs[name] for name in INPUT_NAMES), path,
                **TORCHSCRIPT_EXPORTER, opset_version=opset,
                input_names=list(INPUT_NAMES),
                output_names=list(OUTPUT_NAMES), do_constant_folding=True)
    finally:
        model.inference_precision = precision
    return path
