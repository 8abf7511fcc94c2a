# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Image and label-field loading for the MonoDGP pipelines.

Modified from mmdet3d 1.4.0 ``mmdet3d/datasets/transforms/loading.py``
(``LoadImageFromFileMono3D``): errors name the image file and the sample,
and the KITTI label fields that the MonoDGP object filter needs
(truncation, occlusion) are loaded after mmdet3d's ``LoadAnnotations3D``.
"""
import os.path as osp
from typing import Optional

import mmcv
import numpy as np
from mmcv.transforms import BaseTransform
from mmdet3d.datasets.transforms import LoadImageFromFileMono3D
from mmdet3d.registry import TRANSFORMS

from ...errors import InputError
from ...kitti_io import CAM_KEY

__all__ = [
    'ImageLoadError', 'MonoDGPLoadImageFromFile', 'MonoDGPLoadLabelFields',
    'flatten_bbox_labels', 'image_problem', 'named_image_error'
]

#: Label fields copied from ``ann_info`` with their dtype and fill value for
#: infos that lack them (e.g. mmdet3d's ``cam_instances``).
LABEL_FIELDS = (('truncated', np.float32, 0.0), ('occluded', np.int64, 0))


class ImageLoadError(InputError, OSError):
    """An image file is missing or cannot be decoded.

    The message names the file and the sample (``sample_idx``, the dataset
    position, as mmengine sets it).
    """


def _image_path(results: dict) -> Optional[str]:
    """Path of the image ``LoadImageFromFileMono3D`` reads, if any."""
    images = results.get('images', {})
    if CAM_KEY in images:
        return images[CAM_KEY].get('img_path')
    if len(images) == 1:
        return next(iter(images.values())).get('img_path')
    return results.get('img_path')


@TRANSFORMS.register_module()
class MonoDGPLoadImageFromFile(LoadImageFromFileMono3D):
    """``LoadImageFromFileMono3D`` with errors that name the file.

    mmdet3d raises a bare ``FileNotFoundError`` for a missing file and an
    ``AttributeError`` on ``None`` for an undecodable one; here both become
    :class:`ImageLoadError` naming the image path and ``sample_idx``. The
    image is decoded as BGR uint8, as in mmdet3d.

    Required Keys:

    - images (dict): ``images['CAM2']['img_path']`` and ``cam2img``.
    - sample_idx (int, optional): used in error messages.

    Added Keys:

    - img (np.ndarray): BGR uint8, shape (H, W, 3).
    - img_shape (tuple): (H, W).
    - ori_shape (tuple): (H, W).
    - cam2img (list): 4x4 intrinsics of the camera, as in the info.
    """

    def transform(self, results: dict) -> Optional[dict]:
        """Load the image.

        Args:
            results (dict): Result dict from the dataset.

        Returns:
            dict | None: ``results`` with the image, or None when
            ``ignore_empty`` is set and the file is empty or missing.

        Raises:
            ImageLoadError: If the image is missing or cannot be decoded.
        """
        path = _image_path(results)
        try:
            loaded = super().transform(results)
            if loaded is not None and loaded['img'] is None:
                raise ValueError('the image could not be decoded')
        except Exception as err:
            raise ImageLoadError(
                f'Cannot load image {path!r} of sample '
                f'{results.get("sample_idx")}: {type(err).__name__}: '
                f'{err}') from err
        return loaded


def flatten_bbox_labels(results: dict) -> dict:
    """Give ``gt_bboxes_labels`` the shape (N, ) also on empty frames, where
    mmdet3d's ``KittiDataset`` (``cam_instances``) stores ``np.array(0)``.
    """
    if 'gt_bboxes_labels' in results:
        results['gt_bboxes_labels'] = np.asarray(
            results['gt_bboxes_labels'], dtype=np.int64).reshape(-1)
    return results


def image_problem(path: Optional[str]) -> Optional[str]:
    """Why the image at ``path`` cannot be used, or None if it decodes."""
    if not path or not osp.isfile(path):
        return 'the file does not exist'
    if mmcv.imread(path) is None:
        return 'the file is not a decodable image'
    return None


def named_image_error(results: dict, err: Exception) -> Exception:
    """:class:`ImageLoadError` naming the sample's image when that image is
    what failed ``err``; else ``err`` itself.

    For pipelines that start with mmdet3d's ``LoadImageFromFileMono3D``
    (the test pipelines: mmdet3d's inferencer looks for that name), whose
    errors do not name the sample.
    """
    path = _image_path(results)
    problem = image_problem(path)
    if problem is None:
        return err
    return ImageLoadError(f'Cannot load image {path!r} of sample '
                          f'{results.get("sample_idx")}: {problem}')


@TRANSFORMS.register_module()
class MonoDGPLoadLabelFields(BaseTransform):
    """Load the KITTI label fields the MonoDGP object filter needs.

    Runs after mmdet3d's ``LoadAnnotations3D`` (kept as its own step, so
    that mmdet3d's ``browse_dataset.py`` finds it). Copies the per-object
    ``truncated`` and ``occluded`` arrays of ``ann_info`` (written by
    :class:`MonoDGPKittiDataset` from label_2); where ``ann_info`` lacks
    them (mmdet3d's ``cam_instances``) they are filled with 0, so the KITTI
    level rule of :class:`MonoDGPLabelFilter` reduces to the box-height
    rule. It also flattens ``gt_bboxes_labels`` (:func:`flatten_bbox_labels`)
    before anything concatenates them (``Mixup3D``).

    Required Keys:

    - ann_info (dict): with ``gt_labels_3d`` (N, ) and optional
      ``truncated`` (N, ) and ``occluded`` (N, ).

    Added Keys:

    - truncated (np.ndarray): float32, shape (N, ).
    - occluded (np.ndarray): int64, shape (N, ).

    Modified Keys:

    - gt_bboxes_labels (np.ndarray): int64, shape (N, ).
    """

    def transform(self, results: dict) -> dict:
        """Copy the label fields.

        Args:
            results (dict): Result dict from the dataset.

        Returns:
            dict: ``results`` with ``truncated`` and ``occluded``.
        """
        ann_info = results['ann_info']
        num_objs = len(ann_info['gt_labels_3d'])
        for key, dtype, fill in LABEL_FIELDS:
            if key in ann_info:
                results[key] = np.asarray(ann_info[key], dtype=dtype)
            else:
                results[key] = np.full(num_objs, fill, dtype=dtype)
        return flatten_bbox_labels(results)
