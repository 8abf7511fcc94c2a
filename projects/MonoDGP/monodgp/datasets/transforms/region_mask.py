# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Ground truth of MonoDGP's Region Segmentation Head.

Re-implements ``obj_region`` of the official MonoDGP
``lib/datasets/kitti/kitti_dataset.py`` (https://github.com/PuFanqi23/MonoDGP;
paper https://arxiv.org/abs/2501.16753, Sec. 3.4).
"""
import numpy as np
from mmcv.transforms import BaseTransform
from mmdet3d.registry import TRANSFORMS

__all__ = ['MonoDGPRegionMask', 'paint_region_mask']

#: Key of the mask in the pipeline results (and in the data sample).
REGION_MASK_KEY = 'gt_region_mask'


def paint_region_mask(bboxes: np.ndarray,
                      height: int,
                      width: int,
                      clip_both_ends: bool = False) -> np.ndarray:
    """Paint boxes into a bool (height, width) mask.

    Each box's bounds are clipped and truncated to int (``int()``, i.e.
    towards zero), then ``mask[y1:y2, x1:x2] = True``.

    With ``clip_both_ends=False`` (the official code) only ``x1, y1`` are
    clipped from below (at 0) and ``x2, y2`` from above (at the size), so a
    box that ends left of / above the mask by 1 px or more (``x2 <= -1``)
    gives a negative slice end, which Python counts from the far edge: it
    paints columns ``[0, width + int(x2))`` (rows alike), almost the whole
    width. With ``clip_both_ends=True`` both ends are clipped to
    [0, size] and such a box paints nothing. Otherwise the two agree.

    Args:
        bboxes (np.ndarray): (N, 4) xyxy boxes in mask pixels.
        height (int): Mask height.
        width (int): Mask width.
        clip_both_ends (bool): Clip both ends of each side. Defaults to
            False (official).

    Returns:
        np.ndarray: bool mask, shape (height, width).
    """
    mask = np.zeros((height, width), dtype=bool)
    for x1, y1, x2, y2 in np.asarray(bboxes, np.float64).reshape(-1, 4):
        if clip_both_ends:
            x1, x2 = np.clip((x1, x2), 0, width)
            y1, y2 = np.clip((y1, y2), 0, height)
        mask[int(max(y1, 0)):int(min(y2, height)),
             int(max(x1, 0)):int(min(x2, width))] = True
    return mask


@TRANSFORMS.register_module()
class MonoDGPRegionMask(BaseTransform):
    """Paint the region mask from the objects' input-pixel 2D boxes.

    Place it after :class:`MonoDGPLabelFilter` (class, level, depth) and
    :class:`MonoDGPAffineResize`, and before :class:`MonoDGPCenterFilter`:
    as in the official code, objects later dropped because their projected
    centre is off the input or off their box still paint the mask, and
    Mixup3D partner objects paint it too.

    By default a box that ends 1 px or more left of / above the input
    paints almost the whole width / height, as in the official code (see
    :func:`paint_region_mask`); ``clip_both_ends=True`` paints nothing
    for it.

    Required Keys:

    - img_shape: (input_h, input_w).
    - gt_bboxes (np.ndarray): (N, 4) xyxy, input pixels.

    Added Keys:

    - gt_region_mask (np.ndarray): bool, shape (input_h, input_w).

    Args:
        clip_both_ends (bool): Clip both ends of each box side to the
            input. Defaults to False (official).
    """

    def __init__(self, clip_both_ends: bool = False) -> None:
        self.clip_both_ends = clip_both_ends

    def transform(self, results: dict) -> dict:
        """Add ``results['gt_region_mask']``.

        Args:
            results (dict): Pipeline results.

        Returns:
            dict: ``results`` with the mask.
        """
        height, width = results['img_shape'][:2]
        results[REGION_MASK_KEY] = paint_region_mask(results['gt_bboxes'],
                                                     height, width,
                                                     self.clip_both_ends)
        return results

    def __repr__(self) -> str:
        """str: Return a string that describes the module."""
        return (f'{self.__class__.__name__}('
                f'clip_both_ends={self.clip_both_ends})')
