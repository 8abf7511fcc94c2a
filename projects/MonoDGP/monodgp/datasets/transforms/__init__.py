# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""MonoDGP data transforms, registered in ``mmdet3d.registry.TRANSFORMS``.

Training order (see ``configs/_base_/datasets/kitti-mono3d-monodgp.py``):
load -> photometric -> flip -> Mixup3D -> alpha target -> label filter ->
affine resize -> region mask -> centre filter -> pack.
"""
from .affine_resize import MonoDGPAffineResize
from .alpha_target import MonoDGPAlphaTarget
from .flip import MonoDGPRandomFlip3D
from .loading import (ImageLoadError, MonoDGPLoadImageFromFile,
                      MonoDGPLoadLabelFields)
from .mixup3d import Mixup3D
from .object_filter import MonoDGPCenterFilter, MonoDGPLabelFilter
from .pack import PackMonoDGPInputs
from .photometric import MonoDGPPhotoMetricDistortion
from .region_mask import MonoDGPRegionMask

__all__ = [
    'ImageLoadError', 'MonoDGPLoadImageFromFile', 'MonoDGPLoadLabelFields',
    'MonoDGPPhotoMetricDistortion', 'MonoDGPRandomFlip3D', 'Mixup3D',
    'MonoDGPAlphaTarget', 'MonoDGPLabelFilter', 'MonoDGPAffineResize',
    'MonoDGPRegionMask', 'MonoDGPCenterFilter', 'PackMonoDGPInputs'
]
