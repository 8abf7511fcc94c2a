# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Pack MonoDGP samples into ``inputs`` and ``Det3DDataSample``.

Modified from mmdet3d 1.4.0 ``Pack3DDetInputs``
(``mmdet3d/datasets/transforms/formating.py``).
"""
from typing import Sequence

import numpy as np
import torch
from mmdet3d.datasets.transforms import Pack3DDetInputs
from mmdet3d.registry import TRANSFORMS

from .loading import flatten_bbox_labels
from .region_mask import REGION_MASK_KEY

__all__ = ['PackMonoDGPInputs', 'MONODGP_META_KEYS']

#: mmdet3d's default meta keys plus the crop scale of the affine.
MONODGP_META_KEYS = ('img_path', 'ori_shape', 'img_shape', 'lidar2img',
                     'depth2img', 'cam2img', 'pad_shape', 'scale_factor',
                     'flip', 'pcd_horizontal_flip', 'pcd_vertical_flip',
                     'box_mode_3d', 'box_type_3d', 'img_norm_cfg',
                     'num_pts_feats', 'pcd_trans', 'sample_idx',
                     'pcd_scale_factor', 'pcd_rotation', 'pcd_rotation_angle',
                     'lidar_path', 'transformation_3d_flow', 'trans_mat',
                     'affine_aug', 'sweep_img_metas', 'ori_cam2img',
                     'cam2global', 'crop_offset', 'img_crop_offset',
                     'resize_img_shape', 'lidar2cam', 'ori_lidar2img',
                     'num_ref_frames', 'num_views', 'ego2global',
                     'axis_align_matrix', 'crop_scale')
#: Extra per-instance 3D keys (packed into ``gt_instances_3d``).
EXTRA_INSTANCE_3D_KEYS = ('alphas', )


@TRANSFORMS.register_module()
class PackMonoDGPInputs(Pack3DDetInputs):
    """``Pack3DDetInputs`` that also carries MonoDGP's targets.

    The contract with the MonoDGP model (training; at test time only
    ``inputs['img']`` and the metainfo are set):

    - ``inputs['img']``: uint8 (3, input_h, input_w) BGR tensor; the data
      preprocessor stacks it to ``inputs['imgs']`` (bs, 3, 384, 1280) and,
      with ``bgr_to_rgb=True`` and ImageNet mean/std in 0..255, normalises
      it as the official RGB/255 + mean/std.
    - ``gt_instances.bboxes``: float32 (N, 4) xyxy label 2D boxes in input
      pixels; ``gt_instances.labels``: int64 (N, ).
    - ``gt_instances_3d.bboxes_3d``: ``CameraInstance3DBoxes`` (N, 7),
      bottom centre, original camera frame, after the flip (mirrored so
      that, with the original ``ori_cam2img``, its gravity centre projects
      onto the flipped centre; yaw ``pi - ry``).
    - ``gt_instances_3d.labels_3d``: int64 (N, ).
    - ``gt_instances_3d.centers_2d``: float32 (N, 2) projected 3D centre,
      input pixels.
    - ``gt_instances_3d.depths``: float32 (N, ), z times ``crop_scale``.
    - ``gt_instances_3d.alphas``: float32 (N, ) alpha target in [-pi, pi],
      from the flipped yaw and the flipped original-pixel box centre with
      the original intrinsics.
    - ``data_sample.gt_region_mask``: bool tensor (input_h, input_w), set
      with ``set_field`` (a plain tensor rather than ``PixelData``: data
      samples are not stacked by the collate function, so ``PixelData``
      would only add a leading channel dimension).
    - metainfo: ``ori_cam2img`` (original 4x4 intrinsics, untouched by
      flip and affine), ``cam2img`` (the projection of the packed input
      image: ``trans_mat`` times the original), ``ori_shape`` /
      ``img_shape`` ((H, W) original / input),
      ``crop_scale`` (float), ``trans_mat`` (float32 3x3, original ->
      input pixels), ``flip``, ``sample_idx`` (dataset position, as mmdet3d),
      ``img_path``, ``box_type_3d``, ``lidar2cam``.

    Required Keys:

    - as ``Pack3DDetInputs``, plus optional ``alphas`` and
      ``gt_region_mask``.

    Added Keys:

    - inputs, data_samples

    Args:
        keys (Sequence[str]): Keys to pack; besides ``Pack3DDetInputs``'
            keys, 'alphas' and 'gt_region_mask' are accepted.
        meta_keys (Sequence[str]): Meta keys. Defaults to
            :data:`MONODGP_META_KEYS`.
    """

    def __init__(self,
                 keys: Sequence[str],
                 meta_keys: Sequence[str] = MONODGP_META_KEYS) -> None:
        # NOTE: the region mask is set on the data sample here, the other
        # keys go through Pack3DDetInputs (which rejects unknown keys).
        self.pack_region_mask = REGION_MASK_KEY in keys
        super().__init__(
            keys=tuple(k for k in keys if k != REGION_MASK_KEY),
            meta_keys=tuple(meta_keys))
        self.INSTANCEDATA_3D_KEYS = (
            list(Pack3DDetInputs.INSTANCEDATA_3D_KEYS) +
            list(EXTRA_INSTANCE_3D_KEYS))

    def pack_single_results(self, results: dict) -> dict:
        """Pack one sample.

        Args:
            results (dict): Pipeline results.

        Returns:
            dict: ``inputs`` and ``data_samples`` (Det3DDataSample).
        """
        # also here: browse_dataset.py packs without MonoDGPLoadLabelFields
        flatten_bbox_labels(results)
        for key in EXTRA_INSTANCE_3D_KEYS:
            if key in results and isinstance(results[key], np.ndarray):
                results[key] = torch.from_numpy(
                    np.ascontiguousarray(results[key]))
        packed = super().pack_single_results(results)
        if self.pack_region_mask and REGION_MASK_KEY in results:
            mask = torch.from_numpy(
                np.ascontiguousarray(results[REGION_MASK_KEY], dtype=bool))
            packed['data_samples'].set_field(mask, REGION_MASK_KEY)
        return packed

    def __repr__(self) -> str:
        """str: Return a string that describes the module."""
        return (f'{super().__repr__()}'
                f'(pack_region_mask={self.pack_region_mask})')
