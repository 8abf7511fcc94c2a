# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Pictures of predictions: the projected 3D boxes on the image and a
bird's-eye view, drawn with mmdet3d's ``Det3DLocalVisualizer`` (matplotlib
Agg canvas, works headless on CPU); ``tools/infer.py`` writes both."""
import warnings
from typing import List, Sequence, Tuple

import mmcv
import numpy as np
import torch
from mmdet3d.structures import CameraInstance3DBoxes, Det3DDataSample

from .kitti_io import MONO3D_CLASSES

__all__ = ['draw_image_boxes', 'draw_bev_boxes']

#: BEV canvas size in pixels and pixels per metre (60 m ahead, +-30 m).
BEV_SHAPE = 900
BEV_SCALE = 15
#: Boxes with a corner closer than this (metres) are not projected.
MIN_DRAW_DEPTH = 0.1
#: Name of the visualizer instance the drawing functions share.
VISUALIZER_NAME = 'monodgp-inference'
#: Colours (RGB) per class index.
PALETTE = ((220, 20, 60), (255, 165, 0), (0, 200, 255))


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
                     class_names: Sequence[str] = MONO3D_CLASSES) -> str:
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
                   class_names: Sequence[str] = MONO3D_CLASSES,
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
