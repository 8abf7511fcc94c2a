# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""MonoDGP datasets, samplers and transforms (registered in mmdet3d's
registries)."""
from .monodgp_kitti_dataset import MonoDGPKittiDataset
from .monodgp_waymo_dataset import MonoDGPWaymoDataset
from .samplers import MonoDGPResumableSampler
from .transforms import (ImageLoadError, Mixup3D, MonoDGPAffineResize,
                         MonoDGPAlphaTarget, MonoDGPCenterFilter,
                         MonoDGPLabelFilter, MonoDGPLoadImageFromFile,
                         MonoDGPLoadLabelFields,
                         MonoDGPPhotoMetricDistortion, MonoDGPRandomFlip3D,
                         MonoDGPRegionMask, PackMonoDGPInputs)

__all__ = [
    'MonoDGPKittiDataset', 'MonoDGPWaymoDataset', 'ImageLoadError',
    'MonoDGPLoadImageFromFile', 'MonoDGPLoadLabelFields',
    'MonoDGPPhotoMetricDistortion',
    'MonoDGPRandomFlip3D', 'Mixup3D', 'MonoDGPAlphaTarget',
    'MonoDGPLabelFilter', 'MonoDGPAffineResize', 'MonoDGPRegionMask',
    'MonoDGPCenterFilter', 'PackMonoDGPInputs', 'MonoDGPResumableSampler'
]
