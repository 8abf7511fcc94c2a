# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""KITTI dataset that trains on the label_2 rows, as the official MonoDGP.

Modified from mmdet3d 1.4.0 ``mmdet3d/datasets/kitti_dataset.py`` and
``det3d_dataset.py``.
"""
from typing import Optional

import numpy as np
from mmdet3d.datasets import Det3DDataset, KittiDataset
from mmdet3d.registry import DATASETS
from mmdet3d.structures import Box3DMode, CameraInstance3DBoxes

from ..kitti_io import CAM_KEY
from .mix_dataset_mixin import MixDatasetMixin
from .transforms.center_projection import (CAMERA_Z, CENTER_PROJECTION_KEY,
                                           check_center_projection,
                                           project_centers)

__all__ = ['MonoDGPKittiDataset']

#: label_2 row field -> (ann_info key, dtype, per-instance shape).
LABEL_ROW_FIELDS = (
    ('bbox', 'gt_bboxes', np.float32, (4, )),
    ('bbox_3d', 'gt_bboxes_3d', np.float32, (7, )),
    ('center_2d', 'centers_2d', np.float32, (2, )),
    ('depth', 'depths', np.float32, ()),
    ('truncated', 'truncated', np.float32, ()),
    ('occluded', 'occluded', np.int64, ()),
    ('difficulty', 'difficulty', np.int64, ()),
)
#: label_2 row label field -> ann_info key (mapped to training labels).
LABEL_FIELDS = (('bbox_label', 'gt_bboxes_labels'), ('bbox_label_3d',
                                                     'gt_labels_3d'))
#: Label rows the official code reads per frame (its 50 target slots).
MAX_LABEL_ROWS = 50


@DATASETS.register_module()
class MonoDGPKittiDataset(MixDatasetMixin, KittiDataset):
    """KITTI for MonoDGP: label_2 2D boxes and label fields in training.

    In ``load_type='fov_image_based'`` mmdet3d's ``KittiDataset`` replaces
    ``instances`` by ``cam_instances['CAM2']``, whose 2D boxes are the hulls
    of the projected 3D corners and which have no truncation / occlusion.
    The official MonoDGP (https://github.com/PuFanqi23/MonoDGP) trains on the
    label_2 2D boxes and filters by KITTI level, so with
    ``use_label_2d_boxes=True`` and not ``test_mode`` this dataset reads the
    label_2 rows (``info['instances']``, as mmdet3d's converter writes
    them) into ``ann_info``, with the extra per-instance arrays
    ``truncated`` (float32), ``occluded`` (int64) and ``difficulty``
    (int64, mmdet3d's). DontCare rows (label -1) and classes outside
    ``metainfo['classes']`` are dropped. ``gt_bboxes_3d`` are
    ``CameraInstance3DBoxes`` (bottom centre, camera frame,
    [x, y, z, l, h, w, ry]) converted to ``box_type_3d`` as in mmdet3d.

    Other differences from ``KittiDataset``:

    - In training it passes itself to the pipeline as
      ``results['dataset']`` (as mmdet3d's ``Seg3DDataset`` does for
      ``PolarMix``), for :class:`Mixup3D`.
    - Empty frames (no rows, or only DontCare / other classes) give empty
      arrays of the right shapes; mmdet3d's ``KittiDataset`` raises an
      IndexError on them in fov mode. With ``filter_empty_gt=True``
      (default) such frames, and frames the pipeline empties, are skipped
      in training as in mmdet3d (``prepare_data`` returns None and another
      index is drawn); the MonoDGP configs set False: the official code
      trains on every frame of the split, with or without targets.

    - ``centers_2d`` and ``depths`` (the projected-centre and depth
      targets) are computed at load time from the 3D boxes' gravity
      centres and ``cam2img`` in the ``center_projection`` convention
      (see :mod:`.transforms.center_projection`). The default
      'camera_z' is the official ``Calibration.rect_to_img``: divide by
      z, depth target z. 'homogeneous' keeps the infos' values, mmdet3d's
      ``points_cam2img`` (divide by ``z + P2[2, 3]``, depth target
      ``z + P2[2, 3]``). The infos themselves stay as mmdet3d's converter
      writes them. Every data info carries the convention as
      ``center_projection``, for the flip.

    Test mode, ``sample_idx`` (mmengine's dataset position) and evaluation
    (``KittiMetric`` reads the ann_file itself) are as in mmdet3d.
    With ``use_label_2d_boxes=True`` the ground-plane conversion of
    ``KittiDataset`` (LiDAR only) is skipped in training.

    Args:
        *args: Positional arguments of ``KittiDataset``.
        use_label_2d_boxes (bool): Train on the label_2 rows (True) or on
            mmdet3d's ``cam_instances`` (False). Defaults to True.
        center_projection (str): 'camera_z' (official) or 'homogeneous'
            (mmdet3d). Defaults to 'camera_z'.
        max_label_rows (int, optional): Read only the first rows of a
            label_2 file, DontCare and other classes included, as the
            official code (which has 50 target slots); None reads all.
            Defaults to 50.
        **kwargs: Keyword arguments of ``KittiDataset``.
    """

    def __init__(self,
                 *args,
                 use_label_2d_boxes: bool = True,
                 center_projection: str = CAMERA_Z,
                 max_label_rows: Optional[int] = MAX_LABEL_ROWS,
                 **kwargs) -> None:
        # NOTE: set before super().__init__, which parses the infos.
        self.use_label_2d_boxes = use_label_2d_boxes
        self.center_projection = check_center_projection(center_projection)
        self.max_label_rows = max_label_rows
        super().__init__(*args, **kwargs)

    @property
    def reads_label_rows(self) -> bool:
        """bool: Whether ``ann_info`` is built from the label_2 rows."""
        return self.use_label_2d_boxes and not self.test_mode

    def parse_data_info(self, info: dict) -> dict:
        """Process one raw info (paths, matrices, ``ann_info``).

        Args:
            info (dict): Raw info dict (v2).

        Returns:
            dict: The processed info.
        """
        if self.reads_label_rows:
            # NOTE: skips KittiDataset.parse_data_info, which swaps the
            # label rows for cam_instances in fov_image_based mode.
            info = Det3DDataset.parse_data_info(self, info)
        else:
            info = super().parse_data_info(info)
        info[CENTER_PROJECTION_KEY] = self.center_projection
        return info

    def parse_ann_info(self, info: dict) -> dict:
        """Build ``ann_info`` from ``info['instances']``.

        Args:
            info (dict): Data info.

        Returns:
            dict: Annotation arrays (see the class docstring).
        """
        if self.reads_label_rows:
            ann_info = self._parse_label_rows(info)
        elif len(info['instances']) == 0:
            ann_info = self._empty_ann_info(info)
        else:
            ann_info = super().parse_ann_info(info)
        return self._center_targets(ann_info, info)

    def _center_targets(self, ann_info: dict, info: dict) -> dict:
        """Recompute ``centers_2d`` and ``depths`` unless 'homogeneous'.

        Args:
            ann_info (dict): Annotations with ``gt_bboxes_3d`` (N boxes of
                ``box_type_3d``), ``centers_2d`` (N, 2), ``depths`` (N, ).
            info (dict): Data info (``images['CAM2']``: ``cam2img``,
                ``lidar2cam``).

        Returns:
            dict: ``ann_info`` with float32 targets of the gravity centres
            projected with ``cam2img`` in the ``center_projection``
            convention.
        """
        if self.center_projection != CAMERA_Z or 'centers_2d' not in ann_info:
            return ann_info
        cam = info['images'][CAM_KEY]
        boxes = ann_info['gt_bboxes_3d']
        if not isinstance(boxes, CameraInstance3DBoxes):
            boxes = boxes.convert_to(Box3DMode.CAM,
                                     np.array(cam['lidar2cam']))
        centers, depths = project_centers(
            boxes.gravity_center.double().numpy(), cam['cam2img'],
            self.center_projection)
        ann_info['centers_2d'] = centers.astype(np.float32)
        ann_info['depths'] = depths.astype(np.float32)
        return ann_info

    def _boxes_3d(self, boxes: np.ndarray, info: dict):
        """Camera boxes (N, 7) -> ``box_type_3d``, as KittiDataset does."""
        lidar2cam = np.array(info['images'][CAM_KEY]['lidar2cam'])
        return CameraInstance3DBoxes(boxes).convert_to(
            self.box_mode_3d, np.linalg.inv(lidar2cam))

    def _empty_ann_info(self, info: dict) -> dict:
        """Empty annotation arrays with the shapes of non-empty ones."""
        ann_info = {
            key: np.zeros((0, ) + shape, dtype=dtype)
            for _, key, dtype, shape in LABEL_ROW_FIELDS
        }
        for _, key in LABEL_FIELDS:
            ann_info[key] = np.zeros(0, dtype=np.int64)
        ann_info['gt_bboxes_3d'] = self._boxes_3d(ann_info['gt_bboxes_3d'],
                                                  info)
        ann_info['instances'] = info['instances']
        return ann_info

    def _parse_label_rows(self, info: dict) -> dict:
        """``ann_info`` from the label_2 rows, DontCare/other classes out."""
        rows = [
            row for row in info['instances'][:self.max_label_rows]
            if self.label_mapping[row['bbox_label_3d']] >= 0
        ]
        if not rows:
            return self._empty_ann_info(info)
        ann_info = {}
        for field, key, dtype, shape in LABEL_ROW_FIELDS:
            values = np.array([row[field] for row in rows], dtype=dtype)
            ann_info[key] = values.reshape((-1, ) + shape)
        for field, key in LABEL_FIELDS:
            ann_info[key] = np.array(
                [self.label_mapping[row[field]] for row in rows],
                dtype=np.int64)
        ann_info['gt_bboxes_3d'] = self._boxes_3d(ann_info['gt_bboxes_3d'],
                                                  info)
        ann_info['instances'] = info['instances']
        for label in ann_info['gt_labels_3d']:
            self.num_ins_per_cat[label] += 1
        return ann_info
