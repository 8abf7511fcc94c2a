# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""MonoDGP (CVPR 2025) as an mmdetection3d 1.4 plugin.

Importing this package registers every component in mmdet3d's registries
(configs do it with ``custom_imports``).
"""
from .checkpoint_loader import CheckpointReadError, load_local_checkpoint
from .depth_predictor import DepthPredictor
from .geometry_error_coder import GeometryErrorCoder
from .group_hungarian_assigner import GroupHungarianAssigner
from .layers import (BoxAwareDeformableAttention, DepthGuidedDecoder3D,
                     VisualDecoder2D)
from .losses import (DepthMapFocalLoss, DimAwareL1Loss, HeadingBinLoss,
                     LaplacianDepthLoss, RegionDiceLoss)
from .match_costs import BoxSidesL1Cost, Center3DL1Cost
from .monodgp import MonoDGP
from .monodgp_head import MonoDGPHead
from .region_seg_head import RegionSegmentationHead

__all__ = [
    'CheckpointReadError', 'load_local_checkpoint', 'DepthPredictor',
    'GeometryErrorCoder', 'GroupHungarianAssigner',
    'BoxAwareDeformableAttention', 'DepthGuidedDecoder3D', 'VisualDecoder2D',
    'DepthMapFocalLoss', 'DimAwareL1Loss', 'HeadingBinLoss',
    'LaplacianDepthLoss', 'RegionDiceLoss', 'BoxSidesL1Cost',
    'Center3DL1Cost', 'MonoDGP', 'MonoDGPHead', 'RegionSegmentationHead'
]
