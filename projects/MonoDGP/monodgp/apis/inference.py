# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Single-image inference with MonoDGP: calibration, model, outputs.

The pieces behind ``tools/infer.py``:

- :func:`load_cam2img` reads the intrinsics from a KITTI calib file (``P2``
  line), from a text file with a 3x3 or 3x4 matrix, or from numbers, and
  returns the 4x4 ``cam2img`` of mmdet3d.
- :func:`init_model` builds the model of a config with mmengine's
  ``MODELS`` registry and loads a checkpoint (weights only, refused when it
  does not fit the model).
- :func:`init_runtime_model` puts an exported ONNX graph behind the same
  interface (ONNX Runtime or OpenVINO, ``deployment.RuntimeDetector``).
- :func:`inference_mono_image` runs the config's test pipeline on one image
  file and returns the ``Det3DDataSample``.
- :func:`kitti_result_lines` (written by ``write_kitti_lines``) give the KITTI
  result txt of the config's scoring protocol (:func:`result_protocol`):
  the official MonoDGP result file (the network's alpha and 2D box, see
  ``MonoDGPKittiMetric``), or mmdet3d's ``KittiMetric`` submission
  (``alpha = ry - atan2(x, z)``, clipped 2D boxes) with 4 decimals.
- :func:`draw_image_boxes` / :func:`draw_bev_boxes` paint the projected 3D
  boxes and a bird's-eye view with mmdet3d's ``Det3DLocalVisualizer``
  (matplotlib Agg canvas, works headless on CPU).
"""
import copy
import logging
import os
import os.path as osp
import re
import warnings
from typing import List, Optional, Sequence, Tuple, Union

import mmcv
import numpy as np
import torch
from mmdet3d.structures import (Box3DMode, CameraInstance3DBoxes,
                                Det3DDataSample)
from mmengine.config import Config
from mmengine.dataset import Compose, pseudo_collate
from mmengine.logging import MMLogger
from mmengine.registry import DefaultScope, init_default_scope
from mmengine.runner.checkpoint import _load_checkpoint_to_model
from mmengine.utils import import_modules_from_strings

from ..engine.checkpoint_loader import load_checkpoint_file
from ..engine.checkpoint_match import check_checkpoint_matches
from ..datasets.transforms.loading import ImageLoadError
from ..angles import wrap_angle
from ..evaluation import (KITTI_LINE, MMDET3D_PROTOCOL, OFFICIAL_KITTI_LINE,
                          OFFICIAL_PROTOCOL, PROTOCOLS, format_kitti_lines,
                          official_kitti_anno, write_kitti_lines)
from ..intrinsics import CalibError, check_image_fits, check_intrinsics
from ..kitti_io import CAM_KEY, MONO3D_CLASSES

__all__ = [
    'CalibError', 'cam2img_from_numbers', 'read_cam2img_file', 'load_cam2img',
    'init_model', 'init_runtime_model', 'build_pipeline_input',
    'inference_mono_image',
    'kitti_result_lines', 'result_protocol',
    'draw_image_boxes', 'draw_bev_boxes', 'read_image', 'infer_and_save',
    'DEFAULT_CLASSES',
    'ImageLoadError'
]

#: Class names of the MonoDGP KITTI configs (the logits' order).
DEFAULT_CLASSES = MONO3D_CLASSES
#: Keys of a KITTI calib file holding the left colour camera's projection:
#: ``P2`` (object benchmark) or ``P_rect_02`` (raw ``calib_cam_to_cam``).
CAM2IMG_KEYS = ('P2', 'P_rect_02')
#: Metric whose ``protocol`` argument chooses the result lines (its
#: default is the official protocol; other metrics score as mmdet3d's).
PROTOCOL_METRIC = 'MonoDGPKittiMetric'
#: BEV canvas size in pixels and pixels per metre (60 m ahead, +-30 m).
BEV_SHAPE = 900
BEV_SCALE = 15
#: Boxes with a corner closer than this (metres) are not projected.
MIN_DRAW_DEPTH = 0.1
#: Name of the visualizer instance the drawing functions share.
VISUALIZER_NAME = 'monodgp-inference'
#: Share of the model's weights the checkpoint must give (all of them: a
#: partly loaded model detects nonsense).
INFERENCE_MIN_RATIO = 1.0
#: Colours (RGB) per class index.
PALETTE = ((220, 20, 60), (255, 165, 0), (0, 200, 255))
NUMBER = re.compile(r'[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?')


# ----------------------------------------------------------- calibration
def cam2img_from_numbers(numbers: Sequence[float],
                         source: str = 'calib matrix') -> np.ndarray:
    """The 4x4 ``cam2img`` of a 3x3 or 3x4 matrix given row by row.

    Args:
        numbers (Sequence[float]): 9 (3x3 ``K``) or 12 (3x4 ``P``) numbers.
        source (str): Named in errors. Defaults to 'calib matrix'.

    Returns:
        np.ndarray: float64 (4, 4), last row (0, 0, 0, 1).

    Raises:
        CalibError: If there are not 9 or 12 numbers, or they cannot be a
            camera (:func:`check_intrinsics`).
    """
    values = np.asarray(numbers, dtype=np.float64).reshape(-1)
    if values.size not in (9, 12):
        raise CalibError(
            f'{source}: expected 9 (3x3) or 12 (3x4) numbers for the camera '
            f'intrinsics, got {values.size}')
    mat = values.reshape(3, -1)
    cam2img = np.eye(4)
    cam2img[:3, :mat.shape[1]] = mat
    return check_intrinsics(cam2img, source)


def _parse_numbers(text: str, source: str) -> List[float]:
    """Every number of ``text``; errors name ``source``."""
    tokens = text.replace(',', ' ').replace(';', ' ').split()
    tokens = [t.strip('[]()') for t in tokens]
    tokens = [t for t in tokens if t]
    bad = [t for t in tokens if not NUMBER.fullmatch(t)]
    if bad:
        raise CalibError(
            f'{source}: not a number: {bad[0]!r} (expected a KITTI calib '
            f'file with a "P2:" line, or 9 / 12 numbers)')
    return [float(t) for t in tokens]


def _keyed_lines(text: str) -> dict:
    """``{key: rest}`` of the ``key: values`` lines of a calib text."""
    lines = {}
    for line in text.splitlines():
        key, sep, rest = line.partition(':')
        if sep and key.strip():
            lines[key.strip()] = rest
    return lines


def read_cam2img_file(path: str) -> np.ndarray:
    """The 4x4 ``cam2img`` of a calibration text file.

    Accepts a KITTI calib file (its ``P2:`` or ``P_rect_02:`` line) or a
    file holding only a 3x3 or 3x4 matrix (9 or 12 numbers separated by
    spaces, commas or new lines; brackets are ignored).

    Args:
        path (str): The file.

    Returns:
        np.ndarray: float64 (4, 4).

    Raises:
        CalibError: If the file is missing, unreadable or malformed.
    """
    if not osp.isfile(path):
        raise CalibError(f'Calibration file {path!r} does not exist')
    try:
        with open(path, encoding='utf-8') as f:
            text = f.read()
    except (OSError, UnicodeDecodeError) as err:
        raise CalibError(
            f'Cannot read calibration file {path!r}: {err}') from err
    if not text.strip():
        raise CalibError(f'Calibration file {path!r} is empty')
    keyed = _keyed_lines(text)
    if keyed:
        return _cam2img_from_keyed(keyed, path)
    return cam2img_from_numbers(
        _parse_numbers(text, f'Calibration file {path!r}'),
        f'Calibration file {path!r}')


def _cam2img_from_keyed(keyed: dict, path: str) -> np.ndarray:
    """``cam2img`` of the P2 line of a KITTI calib file."""
    for key in CAM2IMG_KEYS:
        if key in keyed:
            source = f'Calibration file {path!r}, line {key!r}'
            return cam2img_from_numbers(
                _parse_numbers(keyed[key], source), source)
    raise CalibError(
        f'Calibration file {path!r} has no {" or ".join(CAM2IMG_KEYS)} line '
        f'(found: {", ".join(sorted(keyed)) or "none"})')


def load_cam2img(calib: Optional[str] = None,
                 matrix: Optional[Sequence[float]] = None) -> np.ndarray:
    """The 4x4 ``cam2img`` of a calib file or of numbers (exactly one).

    Args:
        calib (str, optional): Calibration file, see
            :func:`read_cam2img_file`.
        matrix (Sequence[float], optional): 9 or 12 numbers, row by row.

    Returns:
        np.ndarray: float64 (4, 4).

    Raises:
        CalibError: If neither or both are given, or they are malformed.
    """
    if (calib is None) == (matrix is None):
        raise CalibError(
            'Give exactly one of a calibration file (--calib) or a matrix '
            '(--calib-matrix)')
    if calib is not None:
        return read_cam2img_file(calib)
    return cam2img_from_numbers(matrix, '--calib-matrix')


# ----------------------------------------------------------------- model
def _load_config(config: Union[str, Config],
                 cfg_options: Optional[dict] = None) -> Config:
    """The config, with options merged and plugin modules imported."""
    if isinstance(config, (str, os.PathLike)):
        config = Config.fromfile(str(config))
    else:
        config = copy.deepcopy(config)
    if cfg_options:
        config.merge_from_dict(cfg_options)
    custom = config.get('custom_imports')
    if custom:
        import_modules_from_strings(**custom)
    return config


def _set_scope(cfg: Config) -> None:
    """Make the config's ``default_scope`` (mmdet3d) the current one."""
    scope = cfg.get('default_scope', 'mmdet3d')
    current = DefaultScope.get_current_instance()
    if current is None or current.scope_name != scope:
        init_default_scope(scope)


def load_config(config: Union[str, Config],
                cfg_options: Optional[dict] = None) -> Config:
    """A copy of the config with ``cfg_options`` merged, its
    ``custom_imports`` imported and its ``default_scope`` current."""
    cfg = _load_config(config, cfg_options)
    _set_scope(cfg)
    return cfg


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
    cfg = _load_config(config, cfg_options)
    _set_scope(cfg)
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
    return tuple(classes or cfg.get('class_names') or DEFAULT_CLASSES)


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
    _set_scope(model.cfg)
    data = _test_pipeline(model.cfg)(build_pipeline_input(img_path, cam2img))
    with torch.no_grad():
        return model.test_step(pseudo_collate([data]))[0]


# ---------------------------------------------------------- KITTI txt
def result_protocol(cfg: Config) -> str:
    """The scoring protocol of the config's test evaluator.

    Returns:
        str: The ``protocol`` of a ``MonoDGPKittiMetric`` (``'official'``
        by default), ``'mmdet3d'`` for any other evaluator.
    """
    evaluators = cfg.get('test_evaluator') or []
    if isinstance(evaluators, dict):
        evaluators = [evaluators]
    for evaluator in evaluators:
        if evaluator.get('type') == PROTOCOL_METRIC:
            return evaluator.get('protocol', OFFICIAL_PROTOCOL)
    return MMDET3D_PROTOCOL


def kitti_result_lines(sample: Det3DDataSample,
                       class_names: Sequence[str] = DEFAULT_CLASSES,
                       img_shape: Optional[Tuple[int, int]] = None,
                       protocol: str = OFFICIAL_PROTOCOL
                       ) -> List[str]:
    """KITTI result lines of a data sample, as ``MonoDGPKittiMetric``'s
    protocol ``protocol`` scores it.

    - ``'official'``: the official MonoDGP result line, ``Class 0.0 0
      alpha x1 y1 x2 y2 h w l x y z ry score`` with 2 decimals, the
      network's alpha (``pred_instances_3d.alphas``) and 2D box, not
      clipped (the official writer's).
    - ``'mmdet3d'``: ``Class -1 -1 ...`` with 4 decimals (``KITTI_LINE``),
      ``alpha = ry - atan2(x, z)`` wrapped to [-pi, pi] and the model's 2D
      box clipped to the image, as ``KittiMetric`` submissions; for models
      without an alpha of their own.

    Args:
        sample (Det3DDataSample): From :func:`inference_mono_image`.
        class_names (Sequence[str]): Names of the label indices.
        img_shape (tuple[int], optional): (h, w) to clip the 2D boxes to
            under ``'mmdet3d'``. Defaults to ``sample.ori_shape``.
        protocol (str): ``'official'`` or ``'mmdet3d'``.

    Returns:
        list[str]: One line per detection, no newline.
    """
    if protocol not in PROTOCOLS:
        raise ValueError(f'protocol must be one of {PROTOCOLS}, got '
                         f'{protocol!r}')
    pred_3d, pred_2d = sample.pred_instances_3d, sample.pred_instances
    if protocol == OFFICIAL_PROTOCOL:
        return format_kitti_lines(
            official_kitti_anno(pred_3d, pred_2d, class_names),
            OFFICIAL_KITTI_LINE)
    h, w = img_shape or sample.metainfo['ori_shape'][:2]
    boxes = pred_3d.bboxes_3d.tensor.detach().cpu().numpy()
    bboxes = pred_2d.bboxes.detach().cpu().numpy().copy()
    bboxes[:, 0::2] = bboxes[:, 0::2].clip(0, w)
    bboxes[:, 1::2] = bboxes[:, 1::2].clip(0, h)
    scores = pred_3d.scores_3d.detach().cpu().numpy()
    labels = pred_3d.labels_3d.detach().cpu().numpy()
    anno = dict(
        name=[class_names[int(label)] for label in labels],
        alpha=wrap_angle(boxes[:, 6] - np.arctan2(boxes[:, 0], boxes[:, 2])),
        bbox=bboxes,
        dimensions=boxes[:, 3:6],  # (l, h, w)
        location=boxes[:, :3],
        rotation_y=boxes[:, 6],
        score=scores)
    return format_kitti_lines(anno, KITTI_LINE)


# -------------------------------------------------------------- drawing
def _visualizer():
    """The shared ``Det3DLocalVisualizer`` of this module (Agg canvas, no
    window); ``set_image`` clears it before every picture."""
    from mmdet3d.visualization import Det3DLocalVisualizer
    return Det3DLocalVisualizer.get_instance(VISUALIZER_NAME)


def _colors(labels: np.ndarray) -> List[Tuple[int, int, int]]:
    """RGB colour per label."""
    return [PALETTE[int(label) % len(PALETTE)] for label in labels]


def _captions(sample: Det3DDataSample,
              class_names: Sequence[str]) -> List[str]:
    """``Class score`` per detection."""
    pred = sample.pred_instances_3d
    return [
        f'{class_names[int(label)]} {float(score):.2f}'
        for label, score in zip(pred.labels_3d, pred.scores_3d)
    ]


def _save_rgb(image: np.ndarray, path: str) -> str:
    """Write an RGB image; return ``path``."""
    if not mmcv.imwrite(image[..., ::-1], path):
        raise OSError(f'Cannot write image {path!r}')
    return path


def draw_image_boxes(img_bgr: np.ndarray, sample: Det3DDataSample,
                     cam2img: np.ndarray, out_path: str,
                     class_names: Sequence[str] = DEFAULT_CLASSES) -> str:
    """Paint the projected 3D boxes and ``Class score`` on the image.

    Args:
        img_bgr (np.ndarray): Original image, BGR uint8.
        sample (Det3DDataSample): Predictions.
        cam2img (np.ndarray): 4x4 intrinsics.
        out_path (str): Output picture.
        class_names (Sequence[str]): Names of the label indices.

    Returns:
        str: ``out_path``.
    """
    vis = _visualizer()
    vis.set_image(np.ascontiguousarray(img_bgr[..., ::-1]))
    pred = sample.pred_instances_3d
    keep = _in_front(pred.bboxes_3d) if len(pred) > 0 else []
    if len(keep) > 0:
        boxes = pred.bboxes_3d[keep].to('cpu')
        colors = _colors(pred.labels_3d[keep].cpu().numpy())
        meta = dict(cam2img=np.asarray(cam2img).tolist())
        tops = sample.pred_instances.bboxes[keep, :2].detach().cpu().numpy()
        captions = [_captions(sample, class_names)[i] for i in keep.tolist()]
        with warnings.catch_warnings():  # boxes may leave the picture
            warnings.simplefilter('ignore', UserWarning)
            vis.draw_proj_bboxes_3d(
                boxes, meta, edge_colors=colors, face_colors=colors,
                alpha=0.2)
            vis.draw_texts(
                captions, tops.clip(0, None), colors='white', font_sizes=10,
                vertical_alignments='bottom',
                bboxes=[dict(facecolor=c, alpha=0.6, pad=0.5,
                             edgecolor='none')
                        for c in np.array(colors) / 255])
    _fix_limits(vis, origin_lower=False)
    return _save_rgb(vis.get_image(), out_path)


def _in_front(boxes: CameraInstance3DBoxes,
              min_depth: float = MIN_DRAW_DEPTH) -> torch.Tensor:
    """Indices of the boxes whose corners are all in front of the camera
    (the others do not project to a closed box)."""
    depth = boxes.corners[..., 2]
    return torch.nonzero((depth > min_depth).all(-1)).flatten().cpu()


def _fix_limits(vis, origin_lower: bool) -> None:
    """Clip the axes to the canvas (drawing outside it rescales them)."""
    vis.ax_save.set_xlim(0, vis.width)
    if origin_lower:
        vis.ax_save.set_ylim(0, vis.height)
    else:
        vis.ax_save.set_ylim(vis.height, 0)


def draw_bev_boxes(sample: Det3DDataSample, out_path: str,
                   class_names: Sequence[str] = DEFAULT_CLASSES,
                   scale: int = BEV_SCALE,
                   bev_shape: int = BEV_SHAPE) -> str:
    """Plot the boxes from above (camera x to the right, z up).

    The camera sits at the bottom centre; the dashed lines are the 90
    degree field of view that ``set_bev_image`` draws, the grid has a line
    every 10 m.

    Args:
        sample (Det3DDataSample): Predictions.
        out_path (str): Output picture.
        class_names (Sequence[str]): Names of the label indices.
        scale (int): Pixels per metre. Defaults to 15.
        bev_shape (int): Canvas size in pixels. Defaults to 900.

    Returns:
        str: ``out_path``.
    """
    vis = _visualizer()
    # set_image sizes the figure to the canvas; set_bev_image does not
    vis.set_image(np.zeros((bev_shape, bev_shape, 3), np.uint8))
    vis.set_bev_image(bev_shape=bev_shape)
    pred = sample.pred_instances_3d
    with warnings.catch_warnings():  # boxes may leave the picture
        warnings.simplefilter('ignore', UserWarning)
        _draw_bev_grid(vis, scale, bev_shape)
        if len(pred) > 0:
            boxes = pred.bboxes_3d.to('cpu')
            colors = _colors(pred.labels_3d.cpu().numpy())
            vis.draw_bev_bboxes(boxes, scale=scale, edge_colors=colors,
                                line_widths=2)
            bev = boxes.bev.numpy()
            positions = np.stack(
                [bev[:, 0] * scale + bev_shape / 2, bev[:, 1] * scale + 5],
                -1)
            vis.draw_texts(
                _captions(sample, class_names), positions, colors=colors,
                font_sizes=9)
    _fix_limits(vis, origin_lower=True)
    return _save_rgb(vis.get_image(), out_path)


def _draw_bev_grid(vis, scale: int, bev_shape: int) -> None:
    """Faint range lines every 10 m with their labels."""
    for metres in range(10, int(bev_shape / scale) + 1, 10):
        row = metres * scale
        vis.draw_lines(
            np.array([0, bev_shape]), np.array([row, row]),
            colors='grey', line_styles=':', line_widths=0.5)
        vis.draw_texts(f'{metres} m', np.array([5, row + 2]),
                       colors='grey', font_sizes=8)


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
