# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Single-image inference with MonoDGP: the model, one image, its files.

The pieces behind ``tools/infer.py``:

- :func:`init_model` builds the model of a config with mmengine's
  ``MODELS`` registry and loads a checkpoint (weights only, refused when it
  does not fit the model).
- :func:`init_runtime_model` puts an exported ONNX graph behind the same
  interface (ONNX Runtime or OpenVINO, ``deployment.RuntimeDetector``).
- :func:`inference_mono_image` runs the config's test pipeline on one image
  file and returns the ``Det3DDataSample``.
- :func:`infer_and_save` writes the KITTI result txt of the config's
  scoring protocol (``evaluation/kitti_results.py``) and the pictures
  (``visualization.py``) of one image.

The intrinsics come from ``intrinsics.load_cam2img``.
"""
import copy
import logging
import os
import os.path as osp
from typing import Optional, Tuple, Union

import mmcv
import numpy as np
import torch
from mmdet3d.structures import (Box3DMode, CameraInstance3DBoxes,
                                Det3DDataSample)
from mmengine.config import Config
from mmengine.dataset import Compose, pseudo_collate
from mmengine.logging import MMLogger
from mmengine.runner.checkpoint import _load_checkpoint_to_model

from ..datasets.transforms.loading import ImageLoadError
from ..engine.checkpoint_loader import load_checkpoint_file
from ..engine.checkpoint_match import check_checkpoint_matches
from ..evaluation import kitti_result_lines, result_protocol, write_kitti_lines
from ..intrinsics import check_image_fits
from ..kitti_io import CAM_KEY, MONO3D_CLASSES
from ..visualization import draw_bev_boxes, draw_image_boxes
from .config import load_config, use_default_scope

__all__ = [
    'init_model', 'init_runtime_model', 'build_pipeline_input',
    'inference_mono_image', 'read_image', 'infer_and_save', 'ImageLoadError'
]

#: Share of the model's weights the checkpoint must give (all of them: a
#: partly loaded model detects nonsense).
INFERENCE_MIN_RATIO = 1.0


# ----------------------------------------------------------------- model
def init_model(config: Union[str, Config],
               checkpoint: Optional[str] = None,
               device: str = 'cpu',
               cfg_options: Optional[dict] = None,
               score_thr: Optional[float] = None,
               trust_checkpoint: bool = False) -> torch.nn.Module:
    """Build a MonoDGP model from a config and load its checkpoint.

    Args:
        config (str | Config): Config file or object; its
            ``custom_imports`` (the plugin) are imported.
        checkpoint (str, optional): Checkpoint file. None initialises the
            weights as training starts (``init_weights``) but without the
            backbone's pretrained ``init_cfg``.
        device (str): Torch device. Defaults to 'cpu'.
        cfg_options (dict, optional): Merged into the config first, e.g.
            ``{'model.backbone.depth': 18}``.
        score_thr (float, optional): Keep detections with a class
            probability >= it (``model.test_cfg.score_thr``, the official
            threshold). Defaults to the config's.
        trust_checkpoint (bool): Read the checkpoint with the full pickle
            (runs its code). Defaults to False.

    Returns:
        nn.Module: The model in eval mode, with ``cfg`` (the config) and
        ``dataset_meta`` (``classes``) attached.

    Raises:
        FileNotFoundError, CheckpointReadError, UnsafeCheckpointError,
        ForeignCheckpointError: If the checkpoint is missing, unreadable,
            needs unsafe types or is not a checkpoint of this model.
    """
    cfg = load_config(config, cfg_options)
    from mmdet3d.registry import MODELS
    model_cfg = copy.deepcopy(cfg.model)
    model_cfg.backbone.init_cfg = None
    if score_thr is not None:
        model_cfg.setdefault('test_cfg', {})['score_thr'] = float(score_thr)
    model = MODELS.build(model_cfg)
    if checkpoint is not None:
        loaded = load_checkpoint_file(
            checkpoint, map_location='cpu', trusted=trust_checkpoint)
        check_checkpoint_matches(model, loaded, checkpoint,
                                 INFERENCE_MIN_RATIO)
        _load_checkpoint_to_model(model, loaded)
    else:
        _init_weights_quietly(model)
    model.cfg = cfg
    model.dataset_meta = dict(classes=_class_names(cfg))
    return model.to(device).eval()


def _init_weights_quietly(model: torch.nn.Module) -> None:
    """``model.init_weights()`` without mmengine's log line per parameter."""
    logger = MMLogger.get_current_instance()
    level = logger.level
    logger.setLevel(logging.WARNING)
    try:
        model.init_weights()
    finally:
        logger.setLevel(level)


def init_runtime_model(config: Union[str, Config],
                       model_file: str,
                       backend: str,
                       cfg_options: Optional[dict] = None,
                       score_thr: Optional[float] = None,
                       threads: Optional[int] = None):
    """An exported graph with the interface of :func:`init_model`'s model.

    Args:
        config (str | Config): The config the graph was exported from.
        model_file (str): The ``.onnx`` of ``tools/deployment/export_onnx.py``.
        backend (str): ``'onnxruntime'`` or ``'openvino'``.
        cfg_options (dict, optional): Merged into the config first.
        score_thr (float, optional): As :func:`init_model`.
        threads (int, optional): Runtime threads (default: its own).

    Returns:
        deployment.RuntimeDetector: With ``cfg``, ``dataset_meta`` and
        ``test_step``.

    Raises:
        BackendUnavailableError: If the backend's package is missing.
        FileNotFoundError: If ``model_file`` is missing.
    """
    from ..deployment import RuntimeDetector
    cfg = load_config(config, cfg_options)
    return RuntimeDetector(cfg, model_file, backend, score_thr, threads,
                           _class_names(cfg))


def _class_names(cfg: Config) -> Tuple[str, ...]:
    """Class names of the config's test dataset (or of the KITTI config)."""
    dataset = cfg.get('test_dataloader', {}).get('dataset', {})
    classes = (dataset.get('metainfo') or {}).get('classes')
    return tuple(classes or cfg.get('class_names') or MONO3D_CLASSES)


# ------------------------------------------------------------- inference
def build_pipeline_input(img_path: str,
                         cam2img: np.ndarray,
                         sample_idx: int = 0) -> dict:
    """The dict the test pipeline's ``MonoDGPLoadImageFromFile`` reads.

    Args:
        img_path (str): Image file.
        cam2img (np.ndarray): 4x4 intrinsics.
        sample_idx (int): Named in loading errors. Defaults to 0.

    Returns:
        dict: ``images['CAM2']`` (``img_path``, ``cam2img``), ``img_path``,
        ``sample_idx``, ``box_type_3d`` and ``box_mode_3d``.
    """
    cam2img = np.asarray(cam2img, dtype=np.float64).tolist()
    return dict(
        images={CAM_KEY: dict(img_path=img_path, cam2img=cam2img)},
        img_path=img_path,
        sample_idx=sample_idx,
        box_type_3d=CameraInstance3DBoxes,
        box_mode_3d=Box3DMode.CAM)


def _test_pipeline(cfg: Config) -> Compose:
    """The config's test pipeline (``test_dataloader.dataset.pipeline``)."""
    dataset = cfg.get('test_dataloader', {}).get('dataset', {})
    pipeline = dataset.get('pipeline') or cfg.get('test_pipeline')
    if not pipeline:
        raise KeyError('The config has no test_dataloader.dataset.pipeline')
    return Compose(copy.deepcopy(pipeline))


def inference_mono_image(model: torch.nn.Module, img_path: str,
                         cam2img: np.ndarray) -> Det3DDataSample:
    """Run the model on one image file.

    Args:
        model (nn.Module): From :func:`init_model`.
        img_path (str): Image file.
        cam2img (np.ndarray): 4x4 intrinsics of the original image.

    Returns:
        Det3DDataSample: With ``pred_instances_3d`` (camera boxes, bottom
        centre; ``scores_3d``; ``labels_3d``; ``alphas``) and 2D
        ``pred_instances`` (``bboxes`` in original pixels).

    Raises:
        ImageLoadError: If the image is missing or cannot be decoded.
    """
    use_default_scope(model.cfg)
    data = _test_pipeline(model.cfg)(build_pipeline_input(img_path, cam2img))
    with torch.no_grad():
        return model.test_step(pseudo_collate([data]))[0]


# ---------------------------------------------------------- end to end
def read_image(img_path: str) -> np.ndarray:
    """Decode an image file as BGR uint8.

    Args:
        img_path (str): Image file.

    Returns:
        np.ndarray: (H, W, 3).

    Raises:
        ImageLoadError: If the file is missing or cannot be decoded.
    """
    if not osp.isfile(img_path):
        raise ImageLoadError(f'Image file {img_path!r} does not exist')
    try:
        img = mmcv.imread(img_path)
    except Exception as err:  # decoder errors differ between backends
        raise ImageLoadError(
            f'Cannot decode image {img_path!r}: {err}') from err
    if img is None or img.size == 0:
        raise ImageLoadError(
            f'Cannot decode image {img_path!r}: not an image file')
    return img


def infer_and_save(model: torch.nn.Module,
                   img_path: str,
                   cam2img: np.ndarray,
                   out_dir: str,
                   calib_source: str = 'calibration') -> dict:
    """Infer one image and write its txt, picture and BEV plot.

    Args:
        model (nn.Module): From :func:`init_model`.
        img_path (str): Image file.
        cam2img (np.ndarray): 4x4 intrinsics.
        out_dir (str): Output folder (created).
        calib_source (str): Where ``cam2img`` came from, named when it does
            not fit the image (:func:`check_image_fits`).

    Returns:
        dict: ``txt``, ``image`` and ``bev`` paths, ``lines`` (the result
        lines) and ``sample`` (the Det3DDataSample).
    """
    img = read_image(img_path)
    check_image_fits(cam2img, img.shape, f'{calib_source} for {img_path}')
    sample = inference_mono_image(model, img_path, cam2img)
    classes = model.dataset_meta['classes']
    stem = osp.splitext(osp.basename(img_path))[0]
    os.makedirs(out_dir, exist_ok=True)
    lines = kitti_result_lines(sample, classes,
                               protocol=result_protocol(model.cfg))
    return dict(
        txt=write_kitti_lines(osp.join(out_dir, f'{stem}.txt'), lines),
        image=draw_image_boxes(img, sample, cam2img,
                               osp.join(out_dir, f'{stem}_3d.png'), classes),
        bev=draw_bev_boxes(sample, osp.join(out_dir, f'{stem}_bev.png'),
                           classes),
        lines=lines,
        sample=sample)
