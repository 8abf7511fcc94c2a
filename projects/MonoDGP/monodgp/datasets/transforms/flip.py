# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Horizontal flip that keeps the original camera intrinsics.

Modified from mmdet3d 1.4.0 ``RandomFlip3D``
(``mmdet3d/datasets/transforms/transforms_3d.py``); follows the flip of the
official MonoDGP ``lib/datasets/kitti/kitti_dataset.py``
(https://github.com/PuFanqi23/MonoDGP, ``aug_calib=False``).
"""
import numpy as np
import torch
from mmdet3d.datasets.transforms import RandomFlip3D
from mmdet3d.registry import TRANSFORMS
from mmdet3d.structures import CameraInstance3DBoxes

from ...angles import wrap_angle
from .center_projection import (CENTER_PROJECTION_KEY, HOMOGENEOUS,
                                project_centers, projection_divisor)

__all__ = ['MonoDGPRandomFlip3D', 'mirror_boxes_3d']

#: Columns of a (x, y, z, l, h, w, yaw) camera box.
X_COL, YAW_COL = 0, 6


def mirror_boxes_3d(
        boxes: CameraInstance3DBoxes,
        cam2img: np.ndarray,
        img_width: float,
        center_projection: str = HOMOGENEOUS) -> CameraInstance3DBoxes:
    """Mirror camera boxes as a horizontally flipped image shows them.

    The flipped image is read with the ORIGINAL intrinsics (as MonoDGP's
    model does), so a box is moved along x until its gravity centre
    projects, with ``cam2img`` and the ``center_projection`` convention
    (see :mod:`.center_projection`), onto the mirrored column ``W - u`` of
    its original projection ``u``; y, z and the size stay, and the yaw
    becomes ``pi - yaw`` wrapped to [-pi, pi]. For a KITTI P2 (zero skew,
    P2[2, :2] = 0) the projected row is unchanged, so
    ``centers_2d -> (W - u, v)`` stays consistent with the boxes.

    Args:
        boxes (CameraInstance3DBoxes): Boxes, bottom centre, camera frame.
        cam2img (np.ndarray): 3x4 or 4x4 projection matrix (original).
        img_width (float): Width W of the image that is flipped.
        center_projection (str): Convention of the projected centres,
            'camera_z' or 'homogeneous'. Defaults to 'homogeneous'
            (mmdet3d's, as the infos store them).

    Returns:
        CameraInstance3DBoxes: The mirrored boxes (a new object).
    """
    proj = np.asarray(cam2img, dtype=np.float64)[:3, :4]
    centre = boxes.gravity_center.double().numpy()
    centers, _ = project_centers(centre, proj, center_projection)
    u_flip = img_width - centers[:, 0]
    # u_flip * (offset + slope * x) = P[0, 0] * x + rest_u, solved for x
    # with y and z fixed.
    offset, slope = projection_divisor(centre, proj, center_projection)
    rest_u = centre @ proj[0, :3] + proj[0, 3] - proj[0, 0] * centre[:, 0]
    x_flip = (u_flip * offset - rest_u) / (proj[0, 0] - u_flip * slope)
    tensor = boxes.tensor.clone()
    tensor[:, X_COL] = torch.from_numpy(x_flip).to(tensor.dtype)
    tensor[:, YAW_COL] = wrap_angle(np.pi - tensor[:, YAW_COL])
    return type(boxes)(tensor, box_dim=boxes.box_dim, with_yaw=boxes.with_yaw)


@TRANSFORMS.register_module()
class MonoDGPRandomFlip3D(RandomFlip3D):
    """Random horizontal flip for MonoDGP that keeps ``cam2img``.

    The image and the 2D boxes are flipped by mmdet's ``RandomFlip``
    (``x1' = W - x2``, ``x2' = W - x1``), ``centers_2d`` by ``u' = W - u``,
    all as in mmdet3d's ``RandomFlip3D`` and in the official code. The
    differences from ``RandomFlip3D``:

    - ``cam2img`` is NOT changed (mmdet3d sets ``cx' = W - cx``). The
      official MonoDGP keeps its calib on flip (``aug_calib=False``) and its
      model decodes every image, flipped or not, with the original
      intrinsics (the geometric depth uses fx only).
    - The 3D boxes are mirrored to match those intrinsics (see
      :func:`mirror_boxes_3d`): their gravity centre projects onto the
      flipped ``centers_2d``, in the convention the centres were computed
      with (``results['center_projection']``, set by
      :class:`MonoDGPKittiDataset`; 'homogeneous', mmdet3d's, when
      absent); mmdet3d's ``x -> -x`` would only match its modified
      ``cx``. The official code never uses the flipped x (it keeps x and
      only uses the projected centre, z, size and yaw).
    - The yaw is wrapped back to [-pi, pi] after ``pi - yaw``, as the
      official code does (mmdet3d leaves it in [0, 2pi]).

    As mmdet's ``RandomFlip``, a ``flip`` already in ``results`` is obeyed,
    which :class:`Mixup3D` uses to flip its partner like the main sample.

    Required Keys:

    - img, img_shape, gt_bboxes (optional), centers_2d (optional)
    - gt_bboxes_3d (CameraInstance3DBoxes, optional)
    - cam2img (list | np.ndarray): original intrinsics (read, not changed).
    - center_projection (str, optional): convention of ``centers_2d``.

    Modified Keys:

    - img, gt_bboxes, centers_2d, gt_bboxes_3d

    Added Keys:

    - flip, flip_direction, pcd_horizontal_flip, pcd_vertical_flip,
      transformation_3d_flow

    Args:
        flip_ratio_bev_horizontal (float): Flip probability. Defaults to 0.
        **kwargs: Other arguments of ``RandomFlip3D``; ``sync_2d`` must stay
            True and vertical flips are not supported.
    """

    def __init__(self, flip_ratio_bev_horizontal: float = 0.0, **kwargs):
        super().__init__(
            flip_ratio_bev_horizontal=flip_ratio_bev_horizontal, **kwargs)
        assert self.sync_2d, 'MonoDGPRandomFlip3D needs sync_2d=True'
        assert not self.flip_ratio_bev_vertical, \
            'MonoDGPRandomFlip3D supports horizontal flips only'

    def random_flip_data_3d(self,
                            input_dict: dict,
                            direction: str = 'horizontal') -> None:
        """Flip ``centers_2d`` and the 3D boxes; keep ``cam2img``.

        Args:
            input_dict (dict): Pipeline results, modified in place.
            direction (str): Must be 'horizontal'.
        """
        assert direction == 'horizontal', direction
        width = input_dict['img_shape'][1]
        if 'centers_2d' in input_dict:
            input_dict['centers_2d'][..., 0] = \
                width - input_dict['centers_2d'][..., 0]
        if self.flip_box3d and 'gt_bboxes_3d' in input_dict:
            boxes = input_dict['gt_bboxes_3d']
            assert isinstance(boxes, CameraInstance3DBoxes), \
                'MonoDGPRandomFlip3D expects camera boxes'
            input_dict['gt_bboxes_3d'] = mirror_boxes_3d(
                boxes, input_dict['cam2img'], width,
                input_dict.get(CENTER_PROJECTION_KEY, HOMOGENEOUS))
