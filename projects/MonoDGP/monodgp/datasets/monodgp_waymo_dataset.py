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
it (LEVEL_2 iff at most 5 points). mmdet3d's infos keep no annotator
difficulty flag (the official tool's ``detection_difficulty_level``, used
where set), so the level comes from the point count alone.
"""
from typing import List

import numpy as np
from mmdet3d.datasets import WaymoDataset
from mmdet3d.registry import DATASETS

from .mix_dataset_mixin import MixDatasetMixin

__all__ = [
    'MonoDGPWaymoDataset', 'WAYMO_LEVEL_1', 'WAYMO_LEVEL_2',
    'UNKNOWN_NUM_PTS', 'waymo_cam_instances', 'difficulty_from_num_pts',
    'lidar_point_counts', 'MATCH_NONE', 'MATCH_PRIMARY', 'MATCH_FALLBACK'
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


#: Where a camera instance's point count came from
#: (:func:`lidar_point_counts`).
MATCH_NONE, MATCH_PRIMARY, MATCH_FALLBACK = range(3)


def _cam_boxes_to_lidar(cam_instances: List[dict],
                        lidar2cam: np.ndarray) -> np.ndarray:
    """Camera boxes (x, y, z, l, h, w, ry) -> (N, 6) LiDAR centre, l, w, h."""
    boxes = np.array([c['bbox_3d'][:6] for c in cam_instances],
                     np.float64).reshape(-1, 6)
    cam2lidar = np.linalg.inv(lidar2cam)
    centre = boxes[:, :3].copy()
    centre[:, 1] -= boxes[:, 4] / 2
    out = np.empty((len(boxes), 6))
    out[:, :3] = centre @ cam2lidar[:3, :3].T + cam2lidar[:3, 3]
    out[:, 3:] = boxes[:, [3, 5, 4]]
    return out


def _lidar_boxes(instances: List[dict]) -> np.ndarray:
    """LiDAR instance boxes -> (N, 6) gravity centre, l, w, h."""
    boxes = np.array([i['bbox_3d'][:6] for i in instances],
                     np.float64).reshape(-1, 6)
    boxes[:, 2] += boxes[:, 5] / 2
    return boxes


def _match_num_pts(boxes: np.ndarray, instances: List[dict]) -> np.ndarray:
    """(N, ) ``num_lidar_pts`` of the nearest matching instance, or -1."""
    out = np.full(len(boxes), UNKNOWN_NUM_PTS, np.int64)
    if len(boxes) == 0 or not instances:
        return out
    lidar = _lidar_boxes(instances)
    pts = np.array(
        [i.get('num_lidar_pts', UNKNOWN_NUM_PTS) for i in instances],
        np.int64)
    centre_err = np.linalg.norm(boxes[:, None, :3] - lidar[None, :, :3],
                                axis=-1)
    size_err = np.abs(boxes[:, None, 3:] - lidar[None, :, 3:]).max(-1)
    ok = (centre_err <= MATCH_CENTER_TOL) & (size_err <= MATCH_SIZE_TOL)
    nearest = np.where(ok, centre_err, np.inf).argmin(1)
    matched = ok.any(1)
    out[matched] = pts[nearest[matched]]
    return out


def lidar_point_counts(info: dict,
                       cam_key: str = DEFAULT_CAM,
                       cam_sync_instances: bool = False):
    """``num_lidar_pts`` of each camera instance, from its LiDAR box.

    A camera instance is matched to the LiDAR instance (``instances``, or
    ``cam_sync_instances`` if asked) whose gravity centre is within
    ``MATCH_CENTER_TOL`` of the camera box's and whose sizes agree to
    ``MATCH_SIZE_TOL``; the nearest wins. mmdet3d derives the camera
    instances from ``instances``; a camera-synced box of a moving object
    can lie farther than the tolerance from it, so with
    ``cam_sync_instances`` the instances left unmatched are matched
    against ``instances`` as a fallback (same objects, same counts).

    Args:
        info (dict): Raw mmdet3d v1.4 Waymo info (one frame).
        cam_key (str): Camera. Defaults to 'CAM_FRONT'.
        cam_sync_instances (bool): Match against ``cam_sync_instances``
            first. Defaults to False.

    Returns:
        tuple[np.ndarray, np.ndarray]: (N, ) int64 point counts (-1 if
        nothing matches) and (N, ) int64 match source (``MATCH_NONE``,
        ``MATCH_PRIMARY``, ``MATCH_FALLBACK``) of the camera instances.
    """
    cam = info.get('cam_instances', {}).get(cam_key, [])
    lidar2cam = np.asarray(info['images'][cam_key]['lidar2cam'], np.float64)
    boxes = _cam_boxes_to_lidar(cam, lidar2cam)
    primary = 'cam_sync_instances' if cam_sync_instances else 'instances'
    num_pts = _match_num_pts(boxes, info.get(primary) or [])
    source = np.where(num_pts == UNKNOWN_NUM_PTS, MATCH_NONE, MATCH_PRIMARY)
    if cam_sync_instances:
        missed = num_pts == UNKNOWN_NUM_PTS
        num_pts[missed] = _match_num_pts(boxes[missed],
                                         info.get('instances') or [])
        source[missed & (num_pts != UNKNOWN_NUM_PTS)] = MATCH_FALLBACK
    return num_pts, source


def waymo_cam_instances(info: dict,
                        cam_key: str = DEFAULT_CAM,
                        cam_sync_instances: bool = False) -> List[dict]:
    """Camera instances of ``cam_key`` with the Waymo label fields added.

    Adds ``truncated`` (0.0), ``occluded`` (0), ``num_lidar_pts``
    (:func:`lidar_point_counts`, -1 if none matches) and ``difficulty``
    (Waymo level, :func:`difficulty_from_num_pts`) to copies of
    ``info['cam_instances'][cam_key]``.

    Args:
        info (dict): Raw mmdet3d v1.4 Waymo info (one frame).
        cam_key (str): Camera. Defaults to 'CAM_FRONT'.
        cam_sync_instances (bool): Match against ``cam_sync_instances``
            first. Defaults to False.

    Returns:
        list[dict]: The augmented camera instances.
    """
    num_pts, _ = lidar_point_counts(info, cam_key, cam_sync_instances)
    levels = difficulty_from_num_pts(num_pts)
    return [
        dict(cam_instance, truncated=0.0, occluded=0,
             num_lidar_pts=int(pts), difficulty=int(level))
        for cam_instance, pts, level in zip(
            info.get('cam_instances', {}).get(cam_key, []), num_pts, levels)
    ]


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
