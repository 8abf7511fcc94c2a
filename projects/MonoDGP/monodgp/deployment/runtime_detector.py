# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""An exported MonoDGP graph behind the detector interface of inference.

:class:`RuntimeDetector` has what ``apis.inference`` uses of a torch model
(``cfg``, ``dataset_meta``, ``test_step``): the config's data preprocessor
normalises the image, an ONNX Runtime or OpenVINO session runs the graph,
:func:`decode_detections` (the head's decoding) makes the detections, and they
come back as the ``Det3DDataSample`` of ``model.test_step``, so
``tools/infer.py --backend onnxruntime|openvino`` writes the same files as the
torch model, and ``tools/test.py --backend`` evaluates the graph with the
config's metric.
"""
import copy
from typing import List, Optional, Tuple

import numpy as np
import torch
from mmdet3d.structures import CameraInstance3DBoxes, Det3DDataSample
from mmengine.structures import InstanceData

from ..errors import InputError
from ..geometry_error_coder import original_height
from ..monodgp_head import original_cam2img
from .decode import DecodeSettings, decode_detections
from .runtimes import open_session

__all__ = ['RuntimeDetector', 'GraphFeeder', 'InputShapeError']

#: KITTI camera boxes are given by their bottom centre.
BOX_ORIGIN = (0.5, 1.0, 0.5)
#: Size of a decoded 3D box.
CODE_SIZE = 7


class InputShapeError(InputError, ValueError):
    """The config's input size is not the exported graph's."""


class GraphFeeder:
    """The graph's inputs of a batch of the config's test pipeline.

    Args:
        cfg (Config): The MonoDGP config (its data preprocessor and the
            head's ``original_mapping``).
        input_shape (tuple[int]): The graph's (h, w).
    """

    def __init__(self, cfg, input_shape) -> None:
        from mmdet3d.registry import MODELS
        self.input_shape = tuple(input_shape)
        self.original_mapping = DecodeSettings.from_model_cfg(
            cfg.model).original_mapping
        self.data_preprocessor = MODELS.build(
            copy.deepcopy(cfg.model.data_preprocessor))

    def __call__(self, data: dict) -> Tuple[dict, List[Det3DDataSample]]:
        """Normalise a collated batch: the graph's inputs (batch-first
        float32 arrays by name) and the batch's samples."""
        with torch.no_grad():
            data = self.data_preprocessor(data, False)
        imgs, samples = data['inputs']['imgs'], data['data_samples']
        return self.graph_inputs(imgs, samples), samples

    def graph_inputs(self, imgs: torch.Tensor,
                     samples: List[Det3DDataSample]) -> dict:
        """The graph's inputs of a normalised batch and its samples.

        Raises:
            InputShapeError: If the batch is not the graph's input size.
        """
        shape = tuple(imgs.shape[-2:])
        if shape != self.input_shape:
            raise InputShapeError(
                f'the network input is {shape[0]}x{shape[1]} (h x w) but the '
                f'exported graph takes {self.input_shape[0]}x'
                f'{self.input_shape[1]}: export with --shape '
                f'{shape[0]} {shape[1]}, or use the config it was exported '
                'with')
        for sample in samples:
            if tuple(sample.metainfo['img_shape'][:2]) != shape:
                raise InputShapeError(
                    f'the image was padded to {shape}: the exported graph '
                    'takes unpadded inputs only (see export_module.py)')
        cam2img = np.stack([
            np.asarray(original_cam2img(s.metainfo), np.float32)
            for s in samples
        ])
        heights = np.array([
            original_height(s.metainfo, self.original_mapping)
            for s in samples
        ], np.float32)
        return dict(img=imgs.numpy().astype(np.float32), cam2img=cam2img,
                    original_height=heights)


class RuntimeDetector:
    """Inference with an exported graph, as ``model.test_step`` does.

    Args:
        cfg (Config): The MonoDGP config the graph was exported from (its
            test pipeline, data preprocessor, head and ``test_cfg``).
        model_file (str): The exported ``.onnx``.
        backend (str): ``'onnxruntime'`` or ``'openvino'``.
        score_thr (float, optional): Class-probability threshold (default:
            the config's, as the torch model).
        threads (int, optional): Runtime threads.
        class_names (tuple[str]): Names of the class logits.
    """

    def __init__(self, cfg, model_file: str, backend: str,
                 score_thr: Optional[float] = None,
                 threads: Optional[int] = None,
                 class_names=()) -> None:
        self.cfg = cfg
        self.backend = backend
        self.session = open_session(backend, model_file, threads)
        self.settings = DecodeSettings.from_model_cfg(cfg.model, score_thr)
        self.feeder = GraphFeeder(cfg, self.session.input_shape)
        self.dataset_meta = dict(classes=tuple(class_names))

    def eval(self) -> 'RuntimeDetector':
        """A graph has no training mode (mmengine's test loop calls this)."""
        return self

    def test_step(self, data: dict) -> List[Det3DDataSample]:
        """Preprocess, run the graph image by image, decode.

        Args:
            data (dict): A collated batch of the test pipeline.

        Returns:
            list[Det3DDataSample]: With ``pred_instances_3d`` and
            ``pred_instances``, as ``MonoDGP.predict``.
        """
        inputs, samples = self.feeder(data)
        for i, sample in enumerate(samples):
            outputs = self.session.run(
                {name: value[i:i + 1] for name, value in inputs.items()})
            dets = decode_detections(
                {name: value[0] for name, value in outputs.items()},
                inputs['cam2img'][i], sample.metainfo, self.settings)
            self._attach(sample, dets)
        return samples

    @staticmethod
    def _attach(sample: Det3DDataSample, dets: dict) -> None:
        """Put decoded detections on ``sample`` as ``MonoDGP.predict``."""
        meta = sample.metainfo
        box_type = meta.get('box_type_3d', CameraInstance3DBoxes)
        tensors = {k: torch.from_numpy(v) for k, v in dets.items()}
        sample.pred_instances_3d = InstanceData(
            bboxes_3d=box_type(
                tensors['bboxes_3d'], box_dim=CODE_SIZE, origin=BOX_ORIGIN),
            scores_3d=tensors['scores'],
            labels_3d=tensors['labels'],
            alphas=tensors['alphas'])
        sample.pred_instances = InstanceData(
            bboxes=tensors['bboxes'], scores=tensors['scores'],
            labels=tensors['labels'])
        sample.set_metainfo(dict(cam2img=original_cam2img(meta)))
