# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Detections from the raw outputs of an exported graph.

The outputs of an exported graph (``export_module.py``) are numpy arrays;
:func:`decode_detections` runs on them the torch head's own decoding
(``monodgp_head.decode_queries``: the top-k of class probabilities, the
threshold, ``GeometryErrorCoder.decode``), so that the runtimes and the
torch model share one decoding.
"""
import copy
import inspect
from typing import Dict, Optional

import numpy as np
import torch
from mmdet3d.registry import TASK_UTILS

from ..geometry_error_coder import GeometryErrorCoder
from ..monodgp_head import DEFAULT_TEST_CFG, MonoDGPHead, decode_queries

__all__ = ['decode_detections', 'DecodeSettings']


class DecodeSettings:
    """What decoding needs from a config: its head's coder and test-time
    threshold and top-k (:meth:`from_model_cfg`).

    Args:
        coder (GeometryErrorCoder): The head's box coder.
        score_thr (float): Keep class probabilities >= it.
        max_per_img (int): Top-k of (query, class) pairs.
    """

    def __init__(self, coder: GeometryErrorCoder, score_thr: float,
                 max_per_img: int) -> None:
        self.coder = coder
        self.score_thr = score_thr
        self.max_per_img = max_per_img

    @property
    def original_mapping(self) -> str:
        """The coder's map from network input to original pixels."""
        return self.coder.original_mapping

    @classmethod
    def from_model_cfg(cls, model_cfg: dict,
                       score_thr: Optional[float] = None
                       ) -> 'DecodeSettings':
        """Settings of a MonoDGP ``model`` config: its head's
        ``bbox_coder`` (the head's default coder where the config names
        none) and the model's ``test_cfg``; ``score_thr`` overrides the
        config's."""
        head = model_cfg.get('bbox_head', {})
        coder_cfg = head.get('bbox_coder') or inspect.signature(
            MonoDGPHead).parameters['bbox_coder'].default
        test_cfg = dict(DEFAULT_TEST_CFG, **(model_cfg.get('test_cfg') or {}))
        if score_thr is not None:
            test_cfg['score_thr'] = float(score_thr)
        return cls(TASK_UTILS.build(copy.deepcopy(coder_cfg)),
                   test_cfg['score_thr'], test_cfg['max_per_img'])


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
    tensors = {
        key: torch.from_numpy(np.asarray(outputs[key], np.float32))
        for key in ('cls_scores', 'box6d', 'size_3d', 'depth', 'heading')
    }
    test_cfg = dict(score_thr=settings.score_thr,
                    max_per_img=settings.max_per_img)
    with torch.no_grad():
        dets = decode_queries(
            settings.coder, test_cfg, tensors['cls_scores'], tensors['box6d'],
            tensors['size_3d'], tensors['depth'], tensors['heading'],
            torch.from_numpy(np.asarray(cam2img, np.float32)), img_meta)
    return dict(
        bboxes_3d=dets['bboxes_3d'].numpy(),
        bboxes=dets['bboxes'].numpy(),
        scores=dets['scores'].numpy(),
        labels=dets['labels'].numpy().astype(np.int64),
        alphas=dets['alpha'].numpy())
