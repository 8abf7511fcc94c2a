# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Top-k and box decoding of MonoDGP's raw outputs in numpy.

The outputs of an exported graph (``export_module.py``) become detections
here, without torch: the same steps as ``MonoDGPHead._predict_single`` and
``GeometryErrorCoder.decode`` (the official ``extract_dets_from_outputs``
and ``decode_detections``):

1. class probabilities ``sigmoid(logits)``, the ``max_per_img`` largest
   (query, class) pairs, kept where the probability is >= ``score_thr``;
2. normalised coordinates to original pixels (``original_affine`` of the
   coder: the inverse of the packed ``trans_mat``, or the official image
   size), the projected centre back-projected with the original intrinsics
   at the predicted depth, ``y`` moved to the bottom centre;
3. the observation angle from its bins, ``ry = alpha + atan2(u - cu, fu)``
   with ``u`` the 2D box centre; the score ``prob * exp(-log_sigma)``.
"""
import math
from typing import Dict

import numpy as np

from ..geometry_error_coder import DEFAULT_ORIGINAL_MAPPING, original_affine

__all__ = ['decode_detections', 'DecodeSettings']

#: Smallest decoded 3D size (metres), as ``geometry_error_coder``.
MIN_BOX_SIZE = 0.0


class DecodeSettings:
    """What decoding needs from the config.

    Args:
        num_classes (int): Class logits per query.
        score_thr (float): Keep class probabilities >= it.
        max_per_img (int): Top-k of (query, class) pairs.
        num_heading_bins (int): Bins of the observation angle.
        original_mapping (str): ``'trans_mat'`` or ``'image_size'``
            (``GeometryErrorCoder``).
    """

    def __init__(self, num_classes: int = 3, score_thr: float = 0.2,
                 max_per_img: int = 50, num_heading_bins: int = 12,
                 original_mapping: str = DEFAULT_ORIGINAL_MAPPING) -> None:
        self.num_classes = num_classes
        self.score_thr = score_thr
        self.max_per_img = max_per_img
        self.num_heading_bins = num_heading_bins
        self.original_mapping = original_mapping

    @classmethod
    def from_model_cfg(cls, model_cfg: dict,
                       score_thr: float = None) -> 'DecodeSettings':
        """Settings of a MonoDGP ``model`` config (its head, coder and
        ``test_cfg``); ``score_thr`` overrides the config's."""
        from ..monodgp_head import DEFAULT_TEST_CFG
        head = model_cfg.get('bbox_head', {})
        coder = head.get('bbox_coder', {})
        test_cfg = dict(DEFAULT_TEST_CFG, **(model_cfg.get('test_cfg') or {}))
        if score_thr is not None:
            test_cfg['score_thr'] = float(score_thr)
        return cls(
            num_classes=head.get('num_classes', 3),
            score_thr=test_cfg['score_thr'],
            max_per_img=test_cfg['max_per_img'],
            num_heading_bins=coder.get('num_heading_bins', 12),
            original_mapping=coder.get('original_mapping',
                                       DEFAULT_ORIGINAL_MAPPING))


def _sigmoid(x: np.ndarray) -> np.ndarray:
    return 1.0 / (1.0 + np.exp(-x))


def _wrap(angle: np.ndarray) -> np.ndarray:
    """Wrap to [-pi, pi] (one period at most), as the official code."""
    angle = np.where(angle > math.pi, angle - 2 * math.pi, angle)
    return np.where(angle < -math.pi, angle + 2 * math.pi, angle)


def decode_detections(outputs: Dict[str, np.ndarray], cam2img: np.ndarray,
                      img_meta: dict,
                      settings: DecodeSettings) -> Dict[str, np.ndarray]:
    """Detections of one image.

    Args:
        outputs (dict[str, np.ndarray]): One image's ``cls_scores``
            (num_queries, num_classes), ``box6d`` (num_queries, 6),
            ``size_3d`` (num_queries, 3), ``heading`` (num_queries, 24),
            ``depth`` (num_queries, 2), as the graph gives them.
        cam2img (np.ndarray): Original intrinsics, (3 | 4, 4).
        img_meta (dict): The image's metainfo: ``ori_shape``, the network
            input ``img_shape`` and (``'trans_mat'`` mapping) ``trans_mat``.
        settings (DecodeSettings): Threshold, top-k, coder settings.

    Returns:
        dict[str, np.ndarray]: float32 ``bboxes_3d`` (num_dets, 7) as (x,
        y, z, l, h, w, ry), (x, y, z) the bottom centre, camera frame;
        ``bboxes`` (num_dets, 4) 2D (x1, y1, x2, y2) in original pixels;
        ``scores`` (num_dets, ); int64 ``labels`` (num_dets, ); ``alphas``
        (num_dets, ). Ordered by class probability, largest first.
    """
    logits = np.asarray(outputs['cls_scores'], np.float32)
    probs = _sigmoid(logits).reshape(-1)
    k = min(settings.max_per_img, probs.size)
    index = np.argsort(-probs, kind='stable')[:k]
    probs = probs[index]
    keep = probs >= settings.score_thr
    probs, index = probs[keep], index[keep]
    query, labels = index // settings.num_classes, index % settings.num_classes
    box6d = np.asarray(outputs['box6d'], np.float32)[query]
    size_3d = np.asarray(outputs['size_3d'], np.float32)[query]
    depth, log_sigma = np.asarray(outputs['depth'], np.float32)[query].T
    heading = np.asarray(outputs['heading'], np.float32)[query]

    affine = original_affine(img_meta, settings.original_mapping)

    def to_original(points):
        return points @ affine[:, :2].T + affine[:, 2]

    centre = to_original(box6d[:, :2])
    cx, cy, left, right, top, bottom = box6d.T
    bboxes = np.stack([cx - left, cy - top, cx + right, cy + bottom], -1)
    bboxes = to_original(bboxes.reshape(-1, 2, 2)).reshape(-1, 4)
    cam2img = np.asarray(cam2img, np.float64)
    fu, fv = cam2img[0, 0], cam2img[1, 1]
    cu, cv = cam2img[0, 2], cam2img[1, 2]
    tx = -cam2img[0, 3] / fu if cam2img.shape[1] > 3 else 0.0
    ty = -cam2img[1, 3] / fv if cam2img.shape[1] > 3 else 0.0
    x = (centre[:, 0] - cu) * depth / fu + tx
    y = (centre[:, 1] - cv) * depth / fv + ty + size_3d[:, 0] / 2

    bins = settings.num_heading_bins
    bin_index = heading[:, :bins].argmax(-1)
    residual = heading[np.arange(len(heading)), bins + bin_index]
    alpha = bin_index * (2 * math.pi / bins) + residual
    alpha = np.where(alpha > math.pi, alpha - 2 * math.pi, alpha)
    ry = _wrap(alpha + np.arctan2((bboxes[:, 0] + bboxes[:, 2]) / 2 - cu,
                                  fu))
    h, w, length = np.maximum(size_3d, MIN_BOX_SIZE).T
    bboxes_3d = np.stack([x, y, depth, length, h, w, ry], -1)
    return dict(
        bboxes_3d=bboxes_3d.astype(np.float32),
        bboxes=bboxes.astype(np.float32),
        scores=(probs * np.exp(-log_sigma)).astype(np.float32),
        labels=labels.astype(np.int64),
        alphas=alpha.astype(np.float32))
