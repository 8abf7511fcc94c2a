# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""The object filters of MonoDGP's target encoding.

Re-implements the per-object checks of the official MonoDGP
``lib/datasets/kitti/kitti_dataset.py`` / ``kitti_utils.py``
(https://github.com/PuFanqi23/MonoDGP). The official code checks, per
object: class, KITTI level, depth, [paints the region mask], projected
centre inside the input, projected centre inside the 2D box. The checks
that read only label fields run before the affine
(:class:`MonoDGPLabelFilter`), the geometric ones after it and after
:class:`MonoDGPRegionMask` (:class:`MonoDGPCenterFilter`), which keeps the
official order, so the region mask sees exactly the objects that passed
class, level and depth.
"""
from typing import Optional, Sequence

import numpy as np
from mmcv.transforms import BaseTransform
from mmdet3d.registry import TRANSFORMS

from .instance_fields import MIX_PARTNER_KEY, num_instances, select_instances

__all__ = ['MonoDGPLabelFilter', 'MonoDGPCenterFilter', 'kitti_level_known']

#: KITTI "hard" limits: the loosest level (official ``get_obj_level``).
MIN_BOX_HEIGHT = 25.0
MAX_TRUNCATION = 0.5
MAX_OCCLUSION = 2
#: The official box height is ``y2 - y1 + 1`` (mmdet3d's is ``y2 - y1``).
BOX_HEIGHT_OFFSET = 1.0
#: Column of z in a (x, y, z, l, h, w, yaw) camera box.
Z_COL = 2
#: Objects per image the official target tensors hold.
MAX_OBJS = 50


def kitti_level_known(bboxes: np.ndarray, truncated: np.ndarray,
                      occluded: np.ndarray) -> np.ndarray:
    """Whether the official KITTI level is not 'UnKnown'.

    Official ``Object3d.get_obj_level``: easy, moderate or hard iff
    ``y2 - y1 + 1 >= 25``, ``truncation <= 0.5`` and ``occlusion <= 2``.
    mmdet3d's ``difficulty`` differs: it uses ``y2 - y1 > 25`` (strict, no
    +1), so boxes 24 to 25 px tall are 'hard' here and -1 there.

    Args:
        bboxes (np.ndarray): (N, 4) xyxy label boxes, original pixels.
        truncated (np.ndarray): (N, ) truncation ratios.
        occluded (np.ndarray): (N, ) occlusion states.

    Returns:
        np.ndarray: bool, shape (N, ).
    """
    bboxes = np.asarray(bboxes, np.float64).reshape(-1, 4)
    height = bboxes[:, 3] - bboxes[:, 1] + BOX_HEIGHT_OFFSET
    return ((height >= MIN_BOX_HEIGHT) & (truncated <= MAX_TRUNCATION) &
            (occluded <= MAX_OCCLUSION))


@TRANSFORMS.register_module()
class MonoDGPLabelFilter(BaseTransform):
    """Drop objects by class, KITTI level and depth (before the affine).

    Keeps an object iff all hold:

    - its label is a training class (``gt_labels_3d >= 0``; the dataset
      maps classes outside ``metainfo['classes']`` and DontCare to -1) and,
      if ``keep_labels`` is given, one of them (the official ``writelist``:
      3 class logits, only Cars trained);
    - its official KITTI level is known (:func:`kitti_level_known`, from
      the label box height in ORIGINAL pixels, truncation and occlusion);
    - ``min_depth <= z`` and, unless it is a Mixup3D partner object and
      ``partner_max_depth`` is False, ``z <= max_depth``, with z the label
      location z (camera frame) of ``gt_bboxes_3d``, not the scaled
      ``depths``.

    The official code uses ``pos_z < 2`` and ``pos_z > 65`` to drop, so both
    bounds are inclusive here.

    Required Keys:

    - gt_bboxes (np.ndarray): (N, 4), original pixels (before the affine).
    - gt_labels_3d, gt_bboxes_3d (CameraInstance3DBoxes)
    - truncated, occluded (np.ndarray): (N, ).
    - mix_partner (np.ndarray, optional): bool (N, ).

    Modified Keys:

    - every per-instance key (``instance_fields.INSTANCE_KEYS``).

    Args:
        min_depth (float): Minimum z in metres. Defaults to 2.
        max_depth (float): Maximum z in metres. Defaults to 65.
        partner_max_depth (bool): Apply ``max_depth`` to Mixup3D partner
            objects too. Defaults to False (official).
        keep_labels (Sequence[int], optional): Labels that are trained;
            None keeps every class of the dataset. Defaults to None.
    """

    def __init__(self,
                 min_depth: float = 2.0,
                 max_depth: float = 65.0,
                 partner_max_depth: bool = False,
                 keep_labels: Optional[Sequence[int]] = None) -> None:
        self.min_depth = min_depth
        self.max_depth = max_depth
        self.partner_max_depth = partner_max_depth
        self.keep_labels = None if keep_labels is None else list(keep_labels)

    def keep_mask(self, results: dict) -> np.ndarray:
        """The bool (N, ) mask of objects that pass.

        Args:
            results (dict): Pipeline results.

        Returns:
            np.ndarray: bool, shape (N, ).
        """
        num_objs = num_instances(results)
        z = results['gt_bboxes_3d'].tensor[:, Z_COL].numpy()
        partner = results.get(MIX_PARTNER_KEY, np.zeros(num_objs, bool))
        near_enough = z <= self.max_depth
        if not self.partner_max_depth:
            near_enough |= partner
        labels = np.asarray(results['gt_labels_3d'])
        is_class = labels >= 0
        if self.keep_labels is not None:
            is_class &= np.isin(labels, self.keep_labels)
        level_known = kitti_level_known(results['gt_bboxes'],
                                        results['truncated'],
                                        results['occluded'])
        return is_class & level_known & (z >= self.min_depth) & near_enough

    def transform(self, results: dict) -> dict:
        """Drop the objects that fail.

        Args:
            results (dict): Pipeline results.

        Returns:
            dict: ``results`` with the kept objects only.
        """
        return select_instances(results, self.keep_mask(results))

    def __repr__(self) -> str:
        """str: Return a string that describes the module."""
        return (f'{self.__class__.__name__}(min_depth={self.min_depth}, '
                f'max_depth={self.max_depth}, '
                f'partner_max_depth={self.partner_max_depth}, '
                f'keep_labels={self.keep_labels})')


@TRANSFORMS.register_module()
class MonoDGPCenterFilter(BaseTransform):
    """Drop objects whose projected 3D centre is off the input or its box.

    After the affine, keeps an object iff its projected 3D centre
    ``(u, v) = centers_2d`` satisfies ``0 <= u < input_w`` and
    ``0 <= v < input_h`` and lies in its 2D box (``l, r, t, b >= 0``:
    ``x1 <= u <= x2``, ``y1 <= v <= y2``; official ``clip_2d=False``).
    Then keeps at most ``max_objs`` objects, the first ones.

    NOTE: the official code reads only the first 50 label rows, before any
    filter, as :class:`MonoDGPKittiDataset` (``max_label_rows``) does; a
    Mixup3D pair has fewer than 50 rows together, so with those 50 rows
    this cap drops nothing the official code keeps.

    Required Keys:

    - img_shape: (input_h, input_w).
    - gt_bboxes (np.ndarray): (N, 4), input pixels.
    - centers_2d (np.ndarray): (N, 2), input pixels.

    Modified Keys:

    - every per-instance key (``instance_fields.INSTANCE_KEYS``).

    Args:
        max_objs (int): Maximum objects kept. Defaults to 50.
    """

    def __init__(self, max_objs: int = MAX_OBJS) -> None:
        self.max_objs = max_objs

    @staticmethod
    def keep_mask(results: dict) -> np.ndarray:
        """The bool (N, ) mask of objects whose centre passes.

        Args:
            results (dict): Pipeline results.

        Returns:
            np.ndarray: bool, shape (N, ).
        """
        input_h, input_w = results['img_shape'][:2]
        u, v = np.asarray(results['centers_2d']).reshape(-1, 2).T
        x1, y1, x2, y2 = np.asarray(results['gt_bboxes']).reshape(-1, 4).T
        inside_input = (u >= 0) & (u < input_w) & (v >= 0) & (v < input_h)
        inside_box = (u >= x1) & (x2 >= u) & (v >= y1) & (y2 >= v)
        return inside_input & inside_box

    def transform(self, results: dict) -> dict:
        """Drop the objects that fail and cap the count.

        Args:
            results (dict): Pipeline results.

        Returns:
            dict: ``results`` with the kept objects only.
        """
        keep = self.keep_mask(results)
        keep &= np.cumsum(keep) <= self.max_objs
        return select_instances(results, keep)

    def __repr__(self) -> str:
        """str: Return a string that describes the module."""
        return f'{self.__class__.__name__}(max_objs={self.max_objs})'
