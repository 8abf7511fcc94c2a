# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
from .depth_map_focal_loss import MonoDGPDepthMapFocalLoss
from .dim_aware_l1_loss import MonoDGPDimAwareL1Loss
from .heading_bin_loss import MonoDGPHeadingBinLoss
from .laplacian_depth_loss import MonoDGPLaplacianDepthLoss
from .region_dice_loss import RegionDiceLoss

__all__ = [
    'MonoDGPDepthMapFocalLoss', 'MonoDGPDimAwareL1Loss',
    'MonoDGPHeadingBinLoss', 'MonoDGPLaplacianDepthLoss', 'RegionDiceLoss'
]
