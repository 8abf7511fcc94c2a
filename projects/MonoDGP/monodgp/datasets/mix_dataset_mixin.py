# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""The ``prepare_data`` of MonoDGP's datasets: the dataset goes to Mixup3D.

Modified from mmdet3d 1.4.0 ``mmdet3d/datasets/det3d_dataset.py``
(``Det3DDataset.prepare_data``).
"""
import copy
from typing import Optional

from .transforms.loading import named_image_error

__all__ = ['MixDatasetMixin']


class MixDatasetMixin:
    """``prepare_data`` that hands the dataset to :class:`Mixup3D`.

    Mixed into MonoDGP's KITTI and Waymo datasets (before the mmdet3d base
    class, whose ``prepare_data`` it calls in test mode).
    """

    def prepare_data(self, index: int) -> Optional[dict]:
        """Run the pipeline on sample ``index``.

        As ``Det3DDataset.prepare_data``, plus ``results['dataset'] = self``
        in training; in test mode a sample whose image is missing or cannot
        be decoded raises :class:`ImageLoadError` naming it.

        Args:
            index (int): Dataset position.

        Returns:
            dict | None: The packed sample, or None (training with
            ``filter_empty_gt``) when it has no objects before or after the
            pipeline.
        """
        if self.test_mode:
            try:
                return super().prepare_data(index)
            except Exception as err:
                named = named_image_error(self.get_data_info(index), err)
                if named is err:
                    raise
                raise named from err
        ori_input_dict = self.get_data_info(index)
        input_dict = copy.deepcopy(ori_input_dict)
        input_dict['box_type_3d'] = self.box_type_3d
        input_dict['box_mode_3d'] = self.box_mode_3d
        if self.filter_empty_gt and len(
                input_dict['ann_info']['gt_labels_3d']) == 0:
            return None
        input_dict['dataset'] = self
        example = self.pipeline(input_dict)
        if self.filter_empty_gt and (example is None or len(
                example['data_samples'].gt_instances_3d.labels_3d) == 0):
            return None
        if getattr(self, 'show_ins_var', False) and example is not None:
            self._show_ins_var(
                ori_input_dict['ann_info']['gt_labels_3d'],
                example['data_samples'].gt_instances_3d.labels_3d)
        return example
