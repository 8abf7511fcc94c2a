# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""The observation-angle (alpha) target of MonoDGP.

Re-implements the heading target of the official MonoDGP
``lib/datasets/kitti/kitti_dataset.py`` (``calib.ry2alpha`` on the label's
2D-box centre; https://github.com/PuFanqi23/MonoDGP).
"""
import numpy as np
from mmcv.transforms import BaseTransform
from mmdet3d.registry import TRANSFORMS

from ...angles import wrap_angle
from .flip import YAW_COL

__all__ = ['MonoDGPAlphaTarget', 'ry_to_alpha']


def ry_to_alpha(ry: np.ndarray, u: np.ndarray, cu: float,
                fu: float) -> np.ndarray:
    """alpha = ry - atan2(u - cu, fu), wrapped once into [-pi, pi].

    Args:
        ry (np.ndarray): Yaw angles, shape (N, ).
        u (np.ndarray): Image columns (original pixels), shape (N, ).
        cu (float): Principal point column.
        fu (float): Focal length in pixels.

    Returns:
        np.ndarray: float32 alphas, shape (N, ).
    """
    alpha = np.asarray(ry, np.float64) - np.arctan2(
        np.asarray(u, np.float64) - cu, fu)
    return wrap_angle(alpha).astype(np.float32)


@TRANSFORMS.register_module()
class MonoDGPAlphaTarget(BaseTransform):
    """Compute the per-object alpha target before the affine resize.

    As the official code: ``alpha = ry - atan2(u_c - cu, fu)`` with the
    (flipped) yaw ``ry`` of ``gt_bboxes_3d``, the centre column
    ``u_c = (x1 + x2) / 2`` of the (flipped) label 2D box in ORIGINAL image
    pixels, and ``cu = cam2img[0][2]``, ``fu = cam2img[0][0]`` of the
    original intrinsics. So the model needs no knowledge of flips. Place it
    after the flip and :class:`Mixup3D` and before
    :class:`MonoDGPAffineResize`.

    Required Keys:

    - gt_bboxes (np.ndarray): (N, 4) xyxy, original pixels.
    - gt_bboxes_3d (CameraInstance3DBoxes): N boxes.
    - cam2img (list | np.ndarray): original intrinsics.

    Added Keys:

    - alphas (np.ndarray): float32, shape (N, ), in [-pi, pi].
    """

    def transform(self, results: dict) -> dict:
        """Add ``results['alphas']``.

        Args:
            results (dict): Pipeline results.

        Returns:
            dict: ``results`` with ``alphas``.
        """
        cam2img = np.asarray(results['cam2img'], dtype=np.float64)
        boxes = np.asarray(results['gt_bboxes'], dtype=np.float64)
        u_centre = (boxes[:, 0] + boxes[:, 2]) / 2
        ry = results['gt_bboxes_3d'].tensor[:, YAW_COL].double().numpy()
        results['alphas'] = ry_to_alpha(ry, u_centre, cam2img[0, 2],
                                        cam2img[0, 0])
        return results
