# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
from .depth_map_focal_loss import DepthMapFocalLoss
from .dim_aware_l1_loss import DimAwareL1Loss
from .heading_bin_loss import HeadingBinLoss
from .laplacian_depth_loss import LaplacianDepthLoss
from .region_dice_loss import RegionDiceLoss

__all__ = [
    'DepthMapFocalLoss', 'DimAwareL1Loss', 'HeadingBinLoss',
    'LaplacianDepthLoss', 'RegionDiceLoss'
]
