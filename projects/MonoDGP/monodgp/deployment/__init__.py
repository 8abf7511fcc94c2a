# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Deployment of MonoDGP: ONNX export (:mod:`.export_module`), ONNX Runtime
and OpenVINO sessions (:mod:`.runtimes`, optional packages), INT8
quantization of the graph (:mod:`.quantization`), the numpy decoding of
the graph's outputs (:mod:`.decode`) and the detector interface over a
session (:mod:`.runtime_detector`)."""
from .decode import DecodeSettings, decode_detections
from .export_module import (DEFAULT_OPSET, INPUT_NAMES, OUTPUT_NAMES,
                            ExportShapeError, MonoDGPTensorModule,
                            check_export_shape, config_input_shape,
                            example_inputs, export_onnx)
from .runtime_detector import GraphFeeder, InputShapeError, RuntimeDetector
from .optional import BackendUnavailableError
from .quantization import calibration_inputs, quantize_onnx
from .runtimes import BACKENDS, backend_available, open_session
from .verify import torch_outputs, verify_onnx

__all__ = [
    'DecodeSettings', 'decode_detections', 'DEFAULT_OPSET', 'INPUT_NAMES',
    'OUTPUT_NAMES', 'ExportShapeError', 'MonoDGPTensorModule',
    'check_export_shape', 'config_input_shape', 'example_inputs',
    'export_onnx', 'torch_outputs', 'verify_onnx',
    'InputShapeError', 'GraphFeeder', 'RuntimeDetector', 'BACKENDS',
    'calibration_inputs', 'quantize_onnx',
    'BackendUnavailableError', 'backend_available', 'open_session'
]
