# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""The synthetic KITTI-format demo dataset (rendered, no download)."""
from .synthetic_kitti import DEFAULT_NUM_TEST, create_synthetic_kitti

__all__ = ['DEFAULT_NUM_TEST', 'create_synthetic_kitti']
