# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Mixup3D: blend a training image with another one of the same camera.

Re-implements the Mixup3D of the official MonoDGP
``lib/datasets/kitti/kitti_dataset.py`` (https://github.com/PuFanqi23/MonoDGP;
paper: https://arxiv.org/abs/2501.16753). Draws the partner through
``results['dataset']`` like mmdet3d's ``PolarMix`` / ``LaserMix``
(``mmdet3d/datasets/transforms/transforms_3d.py``).
"""
from typing import Optional, Sequence, Tuple

import numpy as np
from mmcv.transforms import BaseTransform, Compose
from mmdet3d.registry import TRANSFORMS

from ...kitti_io import CAM_KEY
from .flip import MonoDGPRandomFlip3D
from .instance_fields import MIX_PARTNER_KEY, concat_instances, num_instances
from .object_filter import MAX_OBJS

__all__ = ['Mixup3D', 'camera_intrinsics', 'blend_images']

#: Partner draws before giving up (official: 50).
MAX_DRAWS = 50


def camera_intrinsics(cam2img) -> Tuple[float, float, float, float]:
    """(fu, fv, cu, cv) of a 3x3 / 3x4 / 4x4 projection matrix.

    Args:
        cam2img (list | np.ndarray): Projection matrix.

    Returns:
        tuple[float]: (fu, fv, cu, cv).
    """
    mat = np.asarray(cam2img, dtype=np.float64)
    return mat[0, 0], mat[1, 1], mat[0, 2], mat[1, 2]


def blend_images(img_a: np.ndarray, img_b: np.ndarray) -> np.ndarray:
    """50/50 blend of two uint8 images, as PIL's ``Image.blend(a, b, 0.5)``.

    PIL computes ``(uint8)(a + 0.5 * (b - a))``, i.e. ``floor((a + b) / 2)``.

    Args:
        img_a (np.ndarray): uint8 image, shape (H, W, 3).
        img_b (np.ndarray): uint8 image of the same shape.

    Returns:
        np.ndarray: uint8 blended image.
    """
    assert img_a.shape == img_b.shape, (img_a.shape, img_b.shape)
    total = img_a.astype(np.uint16) + img_b.astype(np.uint16)
    return (total // 2).astype(np.uint8)


@TRANSFORMS.register_module()
class Mixup3D(BaseTransform):
    """MonoDGP's Mixup3D.

    With probability ``prob``: draw up to ``max_draws`` random training
    indices (the sample itself may be drawn, as in the official code) and
    take the first whose camera intrinsics (fu, fv, cu, cv) and image size
    equal the sample's and whose label count plus the sample's is below
    ``max_objs`` (raw label_2 rows, DontCare included: official
    ``len(objects_1) + len(objects_2) < max_objs``). The partner is loaded
    with ``pre_transform`` (loading only: it gets NO photometric
    distortion), flipped like the sample, and blended 50/50 with the
    sample's (already distorted and flipped) image in original resolution;
    the crop/scale affine that follows then applies to both. The objects
    are the union, the partner's after the sample's, and carry
    ``results['mix_partner'] = True``; :class:`MonoDGPLabelFilter` skips
    the far-depth cut for them, as the official code. If no partner
    matches, nothing is mixed.

    NOTE: this is the corrected behaviour. Until commit 013aca0
    (2025-08-13, issue #15) the official code flipped the partner's
    objects twice when flip and mixup co-occurred (x negated and the
    projected centre mirrored); the released checkpoints were trained with
    that bug. Here the partner goes through the same
    :class:`MonoDGPRandomFlip3D` as the sample, once.

    The dataset must put itself in ``results['dataset']`` (as mmdet3d's
    ``Seg3DDataset`` does for ``PolarMix``); :class:`MonoDGPKittiDataset`
    does so in training. Order in the pipeline: after the photometric
    distortion and the flip, before :class:`MonoDGPAlphaTarget` and the
    affine.

    Required Keys:

    - img (np.ndarray): uint8, shape (H, W, 3).
    - ori_shape, cam2img (original intrinsics), flip, flip_direction
    - instances (list, optional): raw label rows, for the count.
    - dataset (Det3DDataset): the training dataset.
    - gt_bboxes, gt_bboxes_labels, gt_bboxes_3d, gt_labels_3d, centers_2d,
      depths, truncated, occluded

    Modified Keys:

    - img and the per-instance keys above (when mixed).

    Added Keys:

    - mix_partner (np.ndarray): bool (N, ), True for partner objects
      (only when mixed).
    - mix_sample_idx (int): the partner's ``sample_idx`` (only when mixed).

    Args:
        prob (float): Mixup probability. Defaults to 0.5.
        pre_transform (Sequence[dict]): Loading transforms for the partner
            (image and annotations, the same as the sample's).
        max_objs (int): Bound on the two label counts (strict).
            Defaults to 50.
        max_draws (int): Partner draws. Defaults to 50.
    """

    def __init__(self,
                 pre_transform: Sequence[dict],
                 prob: float = 0.5,
                 max_objs: int = MAX_OBJS,
                 max_draws: int = MAX_DRAWS) -> None:
        assert 0.0 <= prob <= 1.0, prob
        self.prob = prob
        self.max_objs = max_objs
        self.max_draws = max_draws
        self.pre_transform = Compose([
            TRANSFORMS.build(cfg) if isinstance(cfg, dict) else cfg
            for cfg in pre_transform
        ])
        self.flip = MonoDGPRandomFlip3D()

    @staticmethod
    def _label_count(info: dict) -> int:
        """Raw label rows of a sample (``instances``), as the official."""
        if 'instances' in info:
            return len(info['instances'])
        return num_instances(info)

    @staticmethod
    def _info_size(info: dict) -> Optional[Tuple[int, int]]:
        """(H, W) written in the info, None if absent."""
        cam = info.get('images', {}).get(CAM_KEY, {})
        if 'height' in cam and 'width' in cam:
            return int(cam['height']), int(cam['width'])
        return None

    def _matches(self, results: dict, info: dict) -> bool:
        """Whether the info of a candidate may be mixed with ``results``."""
        cam = info.get('images', {}).get(CAM_KEY, {})
        if 'cam2img' not in cam:
            return False
        if camera_intrinsics(cam['cam2img']) != camera_intrinsics(
                results['cam2img']):
            return False
        size = self._info_size(info)
        if size is not None and size != tuple(results['ori_shape'][:2]):
            return False
        total = self._label_count(results) + self._label_count(info)
        return total < self.max_objs

    def _load_partner(self, dataset, index: int) -> dict:
        """Load partner sample ``index`` with ``pre_transform`` (no flip)."""
        partner = dataset.get_data_info(index)
        partner['box_type_3d'] = dataset.box_type_3d
        partner['box_mode_3d'] = dataset.box_mode_3d
        return self.pre_transform(partner)

    def find_partner(self, results: dict) -> Optional[dict]:
        """Draw and load a partner for ``results``.

        Args:
            results (dict): Pipeline results of the main sample.

        Returns:
            dict | None: The loaded partner (not flipped), or None if no
            draw matched.
        """
        dataset = results['dataset']
        for _ in range(self.max_draws):
            index = np.random.randint(len(dataset))
            if not self._matches(results, dataset.get_data_info(index)):
                continue
            partner = self._load_partner(dataset, index)
            if partner is not None and \
                    partner['img'].shape == results['img'].shape:
                return partner
        return None

    def mix(self, results: dict, partner: dict) -> dict:
        """Flip the partner like ``results``, blend, and merge the objects.

        Args:
            results (dict): Main sample (already distorted and flipped).
            partner (dict): Loaded partner sample, not flipped.

        Returns:
            dict: ``results`` with the blended image and the union of the
            objects.
        """
        partner['flip'] = results['flip']
        partner['flip_direction'] = results.get('flip_direction')
        partner = self.flip(partner)
        results[MIX_PARTNER_KEY] = np.zeros(num_instances(results), bool)
        partner[MIX_PARTNER_KEY] = np.ones(num_instances(partner), bool)
        results.update(concat_instances(results, partner))
        results['img'] = blend_images(results['img'], partner['img'])
        results['mix_sample_idx'] = partner.get('sample_idx')
        return results

    def transform(self, results: dict) -> dict:
        """Mix ``results`` with a partner with probability ``prob``.

        Args:
            results (dict): Pipeline results of the main sample.

        Returns:
            dict: Mixed ``results``, or ``results`` unchanged.
        """
        if np.random.rand() >= self.prob:
            return results
        assert 'dataset' in results, \
            'Mixup3D needs results["dataset"] (use MonoDGPKittiDataset)'
        assert 'flip' in results, 'Mixup3D must come after the flip'
        partner = self.find_partner(results)
        if partner is None:
            return results
        return self.mix(results, partner)

    def __repr__(self) -> str:
        """str: Return a string that describes the module."""
        return (f'{self.__class__.__name__}(prob={self.prob}, '
                f'max_objs={self.max_objs}, max_draws={self.max_draws}, '
                f'pre_transform={self.pre_transform})')
