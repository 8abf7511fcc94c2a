# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""MonoDGP (CVPR 2025) as an mmdetection3d 1.4 plugin.

Importing this package registers every component in mmdet3d's registries
(configs do it with ``custom_imports``) and changes nothing else:
``MonoDGPRunner`` (weights-only checkpoints) and ``MonoDGPKittiMetric``
(mmdet3d's KITTI evaluation with a CPU rotated IoU where numba sees no CUDA
device) do their part only where a config uses them.
"""
from .datasets import (Mixup3D, MonoDGPAffineResize, MonoDGPAlphaTarget,
                       MonoDGPCenterFilter, MonoDGPKittiDataset,
                       MonoDGPLabelFilter, MonoDGPLoadImageFromFile,
                       MonoDGPLoadLabelFields, MonoDGPPhotoMetricDistortion,
                       MonoDGPRandomFlip3D, MonoDGPRegionMask,
                       MonoDGPWaymoDataset, PackMonoDGPInputs,
                       MonoDGPResumableSampler)
from .depth_predictor import MonoDGPDepthPredictor
from .engine import (MonoDGPCheckpointMatchHook, CheckpointReadError,
                     MonoDGPInterruptCheckpointHook, MonoDGPMidEpochResumeHook,
                     MonoDGPAdamW, MonoDGPRunner, MonoDGPNonFiniteLossHook,
                     UnsafeCheckpointError, load_checkpoint_file)
from .evaluation import (MonoDGPKittiMetric, MonoDGPWaymoMetric,
                         cpu_rotate_iou)
from .geometry_error_coder import GeometryErrorCoder
from .group_hungarian_assigner import MonoDGPGroupHungarianAssigner
from .layers import (MonoDGPBoxAwareDeformableAttention, DepthGuidedDecoder3D,
                     VisualDecoder2D)
from .losses import (MonoDGPDepthMapFocalLoss, MonoDGPDimAwareL1Loss,
                     MonoDGPHeadingBinLoss, MonoDGPLaplacianDepthLoss,
                     RegionDiceLoss)
from .match_costs import MonoDGPBoxSidesL1Cost, MonoDGPCenter3DL1Cost
from .monodgp import MonoDGP
from .monodgp_head import MonoDGPHead
from .region_seg_head import RegionSegmentationHead

__all__ = [
    'CheckpointReadError', 'UnsafeCheckpointError', 'load_checkpoint_file',
    'Mixup3D', 'MonoDGPAffineResize', 'MonoDGPAlphaTarget',
    'MonoDGPCenterFilter', 'MonoDGPKittiDataset', 'MonoDGPLabelFilter',
    'MonoDGPLoadImageFromFile', 'MonoDGPLoadLabelFields',
    'MonoDGPPhotoMetricDistortion', 'MonoDGPRandomFlip3D', 'MonoDGPRegionMask',
    'PackMonoDGPInputs', 'MonoDGPWaymoDataset', 'MonoDGPKittiMetric',
    'MonoDGPWaymoMetric', 'MonoDGPDepthPredictor', 'cpu_rotate_iou',
    'GeometryErrorCoder', 'MonoDGPGroupHungarianAssigner',
    'MonoDGPBoxAwareDeformableAttention', 'DepthGuidedDecoder3D',
    'VisualDecoder2D', 'MonoDGPDepthMapFocalLoss', 'MonoDGPDimAwareL1Loss',
    'MonoDGPHeadingBinLoss', 'MonoDGPLaplacianDepthLoss', 'RegionDiceLoss',
    'MonoDGPBoxSidesL1Cost', 'MonoDGPCenter3DL1Cost', 'MonoDGP',
    'MonoDGPAdamW', 'MonoDGPHead', 'MonoDGPRunner', 'RegionSegmentationHead',
    'MonoDGPCheckpointMatchHook', 'MonoDGPInterruptCheckpointHook',
    'MonoDGPMidEpochResumeHook', 'MonoDGPNonFiniteLossHook',
    'MonoDGPResumableSampler'
]
