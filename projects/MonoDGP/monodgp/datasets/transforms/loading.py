# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Image and annotation loading for the MonoDGP pipelines.

Modified from mmdet3d 1.4.0 ``mmdet3d/datasets/transforms/loading.py``
(``LoadImageFromFileMono3D``, ``LoadAnnotations3D``): errors name the image
file and the sample, and the KITTI label fields that the MonoDGP object
filter needs (truncation, occlusion) are loaded too.
"""
from typing import Optional

import numpy as np
from mmdet3d.datasets.transforms import (LoadAnnotations3D,
                                         LoadImageFromFileMono3D)
from mmdet3d.registry import TRANSFORMS

__all__ = [
    'ImageLoadError', 'MonoDGPLoadImageFromFile', 'MonoDGPLoadAnnotations3D'
]

#: Camera whose image a KITTI mono sample uses.
DEFAULT_CAM = 'CAM2'
#: Label fields copied from ``ann_info`` with their dtype and fill value for
#: infos that lack them (e.g. mmdet3d's ``cam_instances``).
LABEL_FIELDS = (('truncated', np.float32, 0.0), ('occluded', np.int64, 0))


class ImageLoadError(OSError):
    """An image file is missing or cannot be decoded.

    The message names the file and the sample (``sample_idx``, the dataset
    position, as mmengine sets it).
    """


def _image_path(results: dict) -> Optional[str]:
    """Path of the image ``LoadImageFromFileMono3D`` reads, if any."""
    images = results.get('images', {})
    if DEFAULT_CAM in images:
        return images[DEFAULT_CAM].get('img_path')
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


@TRANSFORMS.register_module()
class MonoDGPLoadAnnotations3D(LoadAnnotations3D):
    """``LoadAnnotations3D`` that also loads the KITTI label fields.

    Besides what mmdet3d's ``LoadAnnotations3D`` loads, it copies the
    per-object ``truncated`` and ``occluded`` arrays of ``ann_info`` (written
    by :class:`MonoDGPKittiDataset` from label_2). Where ``ann_info`` lacks
    them (mmdet3d's ``cam_instances``), they are filled with 0, so the KITTI
    level rule of :class:`MonoDGPLabelFilter` reduces to the box-height rule.
    It also gives ``gt_bboxes_labels`` the shape (N, ) on empty frames, where
    mmdet3d's ``KittiDataset`` stores the scalar ``np.array(0)``.

    Required Keys:

    - ann_info (dict): as for ``LoadAnnotations3D``, plus optional
      ``truncated`` (N, ) and ``occluded`` (N, ).

    Added Keys:

    - gt_bboxes, gt_bboxes_labels, gt_bboxes_3d, gt_labels_3d, centers_2d,
      depths: as for ``LoadAnnotations3D``.
    - truncated (np.ndarray): float32, shape (N, ).
    - occluded (np.ndarray): int64, shape (N, ).

    Args:
        with_label_fields (bool): Whether to load ``truncated`` and
            ``occluded``. Defaults to True.
        **kwargs: Arguments of ``LoadAnnotations3D``.
    """

    def __init__(self, with_label_fields: bool = True, **kwargs) -> None:
        super().__init__(**kwargs)
        self.with_label_fields = with_label_fields

    def transform(self, results: dict) -> dict:
        """Load the annotations.

        Args:
            results (dict): Result dict from the dataset.

        Returns:
            dict: ``results`` with the annotation keys added.
        """
        results = super().transform(results)
        num_objs = len(results['ann_info']['gt_labels_3d'])
        if 'gt_bboxes_labels' in results:
            results['gt_bboxes_labels'] = np.asarray(
                results['gt_bboxes_labels'], dtype=np.int64).reshape(-1)
        if self.with_label_fields:
            ann_info = results['ann_info']
            for key, dtype, fill in LABEL_FIELDS:
                if key in ann_info:
                    results[key] = np.asarray(ann_info[key], dtype=dtype)
                else:
                    results[key] = np.full(num_objs, fill, dtype=dtype)
        return results

    def __repr__(self) -> str:
        """str: Return a string that describes the module."""
        return (f'{super().__repr__()}\n'
                f'    with_label_fields={self.with_label_fields}')
