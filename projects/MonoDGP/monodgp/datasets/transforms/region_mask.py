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


def paint_region_mask(bboxes: np.ndarray, height: int,
                      width: int) -> np.ndarray:
    """Paint boxes into a bool (height, width) mask.

    Each box is clipped to the image and its bounds truncated to int
    (``int()``, i.e. towards zero), then ``mask[y1:y2, x1:x2] = True``.

    NOTE: the official code clips only ``x1, y1`` from below and ``x2, y2``
    from above. A box that ends left of / above the input (``x2 <= -1``)
    then gives a negative slice end and paints almost the whole width
    (height); clipping both ends to [0, size] paints nothing for it.
    Otherwise the two agree.

    Args:
        bboxes (np.ndarray): (N, 4) xyxy boxes in mask pixels.
        height (int): Mask height.
        width (int): Mask width.

    Returns:
        np.ndarray: bool mask, shape (height, width).
    """
    mask = np.zeros((height, width), dtype=bool)
    for x1, y1, x2, y2 in np.asarray(bboxes, np.float64).reshape(-1, 4):
        xmin, xmax = (int(np.clip(x, 0, width)) for x in (x1, x2))
        ymin, ymax = (int(np.clip(y, 0, height)) for y in (y1, y2))
        mask[ymin:ymax, xmin:xmax] = True
    return mask


@TRANSFORMS.register_module()
class MonoDGPRegionMask(BaseTransform):
    """Paint the region mask from the objects' input-pixel 2D boxes.

    Place it after :class:`MonoDGPLabelFilter` (class, level, depth) and
    :class:`MonoDGPAffineResize`, and before :class:`MonoDGPCenterFilter`:
    as in the official code, objects later dropped because their projected
    centre is off the input or off their box still paint the mask, and
    Mixup3D partner objects paint it too.

    Required Keys:

    - img_shape: (input_h, input_w).
    - gt_bboxes (np.ndarray): (N, 4) xyxy, input pixels.

    Added Keys:

    - gt_region_mask (np.ndarray): bool, shape (input_h, input_w).
    """

    def transform(self, results: dict) -> dict:
        """Add ``results['gt_region_mask']``.

        Args:
            results (dict): Pipeline results.

        Returns:
            dict: ``results`` with the mask.
        """
        height, width = results['img_shape'][:2]
        results[REGION_MASK_KEY] = paint_region_mask(results['gt_bboxes'],
                                                     height, width)
        return results
