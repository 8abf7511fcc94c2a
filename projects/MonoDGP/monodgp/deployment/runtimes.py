# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""ONNX Runtime and OpenVINO sessions of an exported MonoDGP graph.

Both are optional (``requirements/deploy.txt``); a missing one raises
:class:`BackendUnavailableError` naming the package. ``onnxruntime`` and
``openvino`` run the graph in float32, what it was exported in (OpenVINO's
CPU plugin would otherwise pick bfloat16 on CPUs with AMX / AVX512-BF16:
its default ``INFERENCE_PRECISION_HINT`` there); ``openvino-bf16`` is that
default, named for what it is
(``tools/analysis_tools/compare_precision.py`` measures what it costs); on
a CPU without bfloat16 instructions OpenVINO runs it in float32, and the
session says so (``precision`` and a warning).
"""
import os.path as osp
import warnings
from typing import Dict, Optional, Union

import numpy as np

from .export_module import INPUT_NAMES, OUTPUT_NAMES
from .optional import BackendUnavailableError, package_available
from .optional import require_package as _require_package

__all__ = ['BACKENDS', 'BackendUnavailableError', 'backend_available',
           'open_session', 'OnnxRuntimeSession', 'OpenVINOSession']

ONNXRUNTIME = 'onnxruntime'
OPENVINO = 'openvino'
OPENVINO_BF16 = 'openvino-bf16'
BACKENDS = (ONNXRUNTIME, OPENVINO, OPENVINO_BF16)
#: pip package of each backend.
PACKAGES = {
    ONNXRUNTIME: 'onnxruntime',
    OPENVINO: 'openvino',
    OPENVINO_BF16: 'openvino'
}
#: OpenVINO's inference precision of each OpenVINO backend.
OPENVINO_PRECISIONS = {OPENVINO: 'f32', OPENVINO_BF16: 'bf16'}


def backend_available(backend: str) -> bool:
    """Whether the package of ``backend`` can be imported."""
    return package_available(PACKAGES[backend])


def _require(backend: str) -> None:
    if backend not in BACKENDS:
        raise ValueError(f'backend must be one of {BACKENDS}, got '
                         f'{backend!r}')
    if not backend_available(backend):
        _require_package(PACKAGES[backend], f'backend {backend!r}')


class OnnxRuntimeSession:
    """An ONNX Runtime CPU session of the graph.

    Args:
        path (str): The ``.onnx`` file.
        threads (int, optional): Intra-op threads (default: the runtime's).
    """

    def __init__(self, path: str, threads: Optional[int] = None) -> None:
        _require(ONNXRUNTIME)
        import onnxruntime as ort
        options = ort.SessionOptions()
        if threads:
            options.intra_op_num_threads = threads
            options.inter_op_num_threads = 1
        self.session = ort.InferenceSession(
            path, options, providers=['CPUExecutionProvider'])
        self.input_shape = tuple(
            int(v) for v in self.session.get_inputs()[0].shape[-2:])

    def run(self, inputs: Dict[str, np.ndarray]) -> Dict[str, np.ndarray]:
        """Outputs by name (:data:`OUTPUT_NAMES`) of float32 inputs."""
        feeds = {name: np.asarray(inputs[name], np.float32)
                 for name in INPUT_NAMES}
        return dict(zip(OUTPUT_NAMES,
                        self.session.run(list(OUTPUT_NAMES), feeds)))


class OpenVINOSession:
    """An OpenVINO CPU model compiled from the graph.

    Args:
        path (str): The ``.onnx`` file (or OpenVINO IR ``.xml``).
        threads (int, optional): Inference threads (default: OpenVINO's).
        backend (str): ``'openvino'`` (float32) or ``'openvino-bf16'``.
    """

    def __init__(self, path: str, threads: Optional[int] = None,
                 backend: str = OPENVINO) -> None:
        _require(backend)
        import openvino as ov
        config = {'INFERENCE_PRECISION_HINT': OPENVINO_PRECISIONS[backend],
                  'PERFORMANCE_HINT': 'LATENCY'}
        if threads:
            config['INFERENCE_NUM_THREADS'] = threads
        core = ov.Core()
        model = core.read_model(path)
        shape = model.inputs[0].get_partial_shape().to_shape()
        self.input_shape = tuple(int(v) for v in shape[-2:])
        self.compiled = core.compile_model(model, 'CPU', config)
        #: what the CPU plugin runs: without bfloat16 instructions it
        #: runs 'f32' whatever the hint asked
        self.precision = self.compiled.get_property(
            'INFERENCE_PRECISION_HINT').get_type_name()
        if self.precision != OPENVINO_PRECISIONS[backend]:
            warnings.warn(
                f'{backend}: OpenVINO runs {self.precision} on this CPU, '
                f'not {OPENVINO_PRECISIONS[backend]} (no bfloat16 '
                f'instructions)')
        self.request = self.compiled.create_infer_request()

    def run(self, inputs: Dict[str, np.ndarray]) -> Dict[str, np.ndarray]:
        """Outputs by name (:data:`OUTPUT_NAMES`) of float32 inputs."""
        feeds = {name: np.asarray(inputs[name], np.float32)
                 for name in INPUT_NAMES}
        results = self.request.infer(feeds)
        by_name = {}
        for port, value in results.items():
            for name in port.get_names():
                by_name[name] = value
        return {name: np.array(by_name[name]) for name in OUTPUT_NAMES}


def open_session(
        backend: str, path: str, threads: Optional[int] = None
) -> Union[OnnxRuntimeSession, OpenVINOSession]:
    """A session of ``backend`` (one of :data:`BACKENDS`) on ``path``.

    Raises:
        BackendUnavailableError: If the backend's package is missing.
        FileNotFoundError: If ``path`` does not exist.
    """
    _require(backend)
    if not osp.isfile(path):
        raise FileNotFoundError(f'Exported model {path!r} does not exist')
    if backend == ONNXRUNTIME:
        return OnnxRuntimeSession(path, threads)
    return OpenVINOSession(path, threads, backend)
