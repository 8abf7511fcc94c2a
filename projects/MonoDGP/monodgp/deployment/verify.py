# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Outputs of an exported graph against the PyTorch model's."""
from typing import Dict, Optional, Sequence

import numpy as np
import torch
from torch import nn

from .export_module import (INPUT_NAMES, OUTPUT_NAMES, MonoDGPTensorModule,
                            example_inputs)
from .runtimes import ONNXRUNTIME, open_session

__all__ = ['torch_outputs', 'verify_onnx']


def torch_outputs(model: nn.Module, inputs: Dict[str, torch.Tensor],
                  input_shape: Sequence[int]) -> Dict[str, np.ndarray]:
    """The graph's outputs computed by the PyTorch model (its own
    sampler and precision)."""
    module = MonoDGPTensorModule(model.eval(), input_shape).eval()
    with torch.no_grad():
        outs = module(*(inputs[name] for name in INPUT_NAMES))
    return {name: out.numpy() for name, out in zip(OUTPUT_NAMES, outs)}


def verify_onnx(model: nn.Module, path: str, input_shape: Sequence[int],
                backend: str = ONNXRUNTIME,
                inputs: Optional[Dict[str, torch.Tensor]] = None
                ) -> Dict[str, float]:
    """Largest absolute difference of every output, runtime vs PyTorch.

    Args:
        model (MonoDGP): The exported model.
        path (str): Its ``.onnx``.
        input_shape (Sequence[int]): Network input (H, W).
        backend (str): ``'onnxruntime'`` or ``'openvino'``.
        inputs (dict, optional): Graph inputs (default: a random image
            with the KITTI camera, :func:`example_inputs`).

    Returns:
        dict[str, float]: Per output name.
    """
    inputs = inputs or example_inputs(input_shape)
    expected = torch_outputs(model, inputs, input_shape)
    got = open_session(backend, path).run(
        {name: value.numpy() for name, value in inputs.items()})
    return {
        name: float(np.abs(got[name] - expected[name]).max())
        for name in OUTPUT_NAMES
    }
