# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Waymo front-camera dataset for MonoDGP (mmdet3d ``fov_image_based``).

Modified from mmdet3d 1.4.0 ``mmdet3d/datasets/waymo_dataset.py``.
mmdet3d's ``WaymoDataset`` in ``fov_image_based`` mode keeps only
``images['CAM_FRONT']`` and ``cam_instances['CAM_FRONT']`` (bottom-centre
camera boxes). Waymo camera instances have no truncation, occlusion or
alpha, and no LiDAR point count (only the LiDAR ``instances`` /
``cam_sync_instances`` carry ``num_lidar_pts``). This subclass fills
``truncated=0`` and ``occluded=0`` (so :class:`MonoDGPLabelFilter`'s KITTI
level rule reduces to the box-height rule), attaches to every camera
instance the ``num_lidar_pts`` of the LiDAR instance it was projected from
(matched by centre and size) and derives the Waymo difficulty level from
it (LEVEL_2 iff at most 5 points).
"""
from typing import List

import numpy as np
from mmdet3d.datasets import WaymoDataset
from mmdet3d.registry import DATASETS

from .monodgp_kitti_dataset import MixDatasetMixin

__all__ = [
    'MonoDGPWaymoDataset', 'WAYMO_LEVEL_1', 'WAYMO_LEVEL_2',
    'UNKNOWN_NUM_PTS', 'waymo_cam_instances', 'difficulty_from_num_pts'
]

#: Waymo difficulty levels (``label_pb2.Label.DifficultyLevel``).
WAYMO_LEVEL_1 = 1
WAYMO_LEVEL_2 = 2
#: Waymo: boxes with at most this many LiDAR points are LEVEL_2.
LEVEL_2_MAX_POINTS = 5
#: ``num_lidar_pts`` of a camera instance without a matching LiDAR box.
UNKNOWN_NUM_PTS = -1
#: Matching tolerance (m) between a camera box centre (moved to the LiDAR
#: frame) and a LiDAR box centre, and between their sizes.
MATCH_CENTER_TOL = 0.5
MATCH_SIZE_TOL = 0.05
#: Camera whose image and instances are used.
DEFAULT_CAM = 'CAM_FRONT'


def difficulty_from_num_pts(num_pts: np.ndarray) -> np.ndarray:
    """Waymo difficulty from LiDAR point counts.

    LEVEL_2 iff ``0 <= num_pts <= 5``; unknown counts (-1) are LEVEL_1.

    Args:
        num_pts (np.ndarray): (N, ) point counts, -1 when unknown.

    Returns:
        np.ndarray: int64 (N, ) levels (1 or 2).
    """
    num_pts = np.asarray(num_pts, dtype=np.int64).reshape(-1)
    is_level_2 = (num_pts >= 0) & (num_pts <= LEVEL_2_MAX_POINTS)
    return np.where(is_level_2, WAYMO_LEVEL_2, WAYMO_LEVEL_1).astype(np.int64)


def _cam_box_to_lidar(bbox_3d: list, lidar2cam: np.ndarray) -> np.ndarray:
    """Camera box (x, y, z, l, h, w, ry) -> LiDAR (centre, l, w, h)."""
    x, y, z, length, height, width = np.asarray(bbox_3d[:6], np.float64)
    centre_cam = np.array([x, y - height / 2, z, 1.0])
    centre = (np.linalg.inv(lidar2cam) @ centre_cam)[:3]
    return np.concatenate([centre, [length, width, height]])


def _lidar_box(instance: dict) -> np.ndarray:
    """LiDAR instance box -> (gravity centre, l, w, h)."""
    x, y, z, length, width, height = np.asarray(instance['bbox_3d'][:6],
                                                np.float64)
    return np.array([x, y, z + height / 2, length, width, height])


def _match_num_pts(cam_instance: dict, lidar_boxes: np.ndarray,
                   lidar_pts: np.ndarray, lidar2cam: np.ndarray) -> int:
    """``num_lidar_pts`` of the LiDAR box a camera box comes from."""
    if len(lidar_boxes) == 0:
        return UNKNOWN_NUM_PTS
    box = _cam_box_to_lidar(cam_instance['bbox_3d'], lidar2cam)
    centre_err = np.linalg.norm(lidar_boxes[:, :3] - box[:3], axis=1)
    size_err = np.abs(lidar_boxes[:, 3:] - box[3:]).max(axis=1)
    ok = (centre_err <= MATCH_CENTER_TOL) & (size_err <= MATCH_SIZE_TOL)
    if not ok.any():
        return UNKNOWN_NUM_PTS
    return int(lidar_pts[np.flatnonzero(ok)[np.argmin(centre_err[ok])]])


def waymo_cam_instances(info: dict,
                        cam_key: str = DEFAULT_CAM,
                        cam_sync_instances: bool = False) -> List[dict]:
    """Camera instances of ``cam_key`` with the Waymo label fields added.

    Adds ``truncated`` (0.0), ``occluded`` (0), ``num_lidar_pts`` (matched
    from the LiDAR instances, -1 if none matches) and ``difficulty`` (Waymo
    level, :func:`difficulty_from_num_pts`) to copies of
    ``info['cam_instances'][cam_key]``.

    Args:
        info (dict): Raw mmdet3d v1.4 Waymo info (one frame).
        cam_key (str): Camera. Defaults to 'CAM_FRONT'.
        cam_sync_instances (bool): Match against ``cam_sync_instances``
            instead of ``instances``. Defaults to False.

    Returns:
        list[dict]: The augmented camera instances.
    """
    key = 'cam_sync_instances' if cam_sync_instances else 'instances'
    lidar_instances = info.get(key) or []
    lidar_boxes = np.array([_lidar_box(i) for i in lidar_instances],
                           np.float64).reshape(-1, 6)
    lidar_pts = np.array(
        [i.get('num_lidar_pts', UNKNOWN_NUM_PTS) for i in lidar_instances],
        np.int64)
    lidar2cam = np.asarray(info['images'][cam_key]['lidar2cam'], np.float64)
    instances = []
    for cam_instance in info.get('cam_instances', {}).get(cam_key, []):
        num_pts = _match_num_pts(cam_instance, lidar_boxes, lidar_pts,
                                 lidar2cam)
        instances.append(
            dict(
                cam_instance,
                truncated=0.0,
                occluded=0,
                num_lidar_pts=num_pts,
                difficulty=int(difficulty_from_num_pts([num_pts])[0])))
    return instances


@DATASETS.register_module()
class MonoDGPWaymoDataset(MixDatasetMixin, WaymoDataset):
    """mmdet3d's Waymo front-camera dataset with MonoDGP's label fields.

    Use with ``load_type='fov_image_based'`` and ``box_type_3d='Camera'``.
    Differences from ``WaymoDataset``:

    - the camera instances get ``truncated``/``occluded`` = 0 and
      ``num_lidar_pts`` / ``difficulty`` (Waymo level), see
      :func:`waymo_cam_instances`; ``ann_info`` carries them as (N, )
      arrays;
    - in training it passes itself to the pipeline as
      ``results['dataset']`` (for :class:`Mixup3D`) and drops frames that
      are empty before or after the pipeline, as
      :class:`MonoDGPKittiDataset`.

    ``sample_idx`` is mmengine's dataset position (after ``load_interval``),
    as for every mmengine dataset.

    Args:
        *args: Positional arguments of ``WaymoDataset``.
        **kwargs: Keyword arguments of ``WaymoDataset``.
    """

    #: Per-instance label fields copied into ``ann_info``.
    LABEL_FIELDS = (('truncated', np.float32), ('occluded', np.int64),
                    ('num_lidar_pts', np.int64), ('difficulty', np.int64))

    def parse_data_info(self, info: dict):
        """Add the Waymo label fields, then parse as ``WaymoDataset``.

        Args:
            info (dict): Raw info of one frame.

        Returns:
            dict | list[dict]: The processed info (one per image).
        """
        if self.load_type == 'fov_image_based':
            cam_instances = dict(info.get('cam_instances', {}))
            cam_instances[self.default_cam_key] = waymo_cam_instances(
                info, self.default_cam_key, self.cam_sync_instances)
            info['cam_instances'] = cam_instances
        return super().parse_data_info(info)

    def parse_ann_info(self, info: dict) -> dict:
        """``WaymoDataset.parse_ann_info`` plus the label-field arrays.

        Args:
            info (dict): Data info with ``instances`` (camera instances).

        Returns:
            dict: Annotation arrays.
        """
        ann_info = super().parse_ann_info(info)
        kept = [
            row for row in info.get('instances', [])
            if self._kept(row)
        ]
        for key, dtype in self.LABEL_FIELDS:
            ann_info[key] = np.array([row.get(key, 0) for row in kept],
                                     dtype=dtype).reshape(-1)
        ann_info['gt_bboxes_labels'] = np.asarray(
            ann_info['gt_bboxes_labels'], dtype=np.int64).reshape(-1)
        return ann_info

    def _kept(self, row: dict) -> bool:
        """Whether ``_remove_dontcare`` keeps an instance (label >= 0)."""
        return self.label_mapping.get(row['bbox_label_3d'], -1) >= 0
