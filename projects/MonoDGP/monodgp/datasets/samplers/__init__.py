# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Data samplers of MonoDGP (registered in mmdet3d's registries)."""
from .resumable_sampler import MonoDGPResumableSampler

__all__ = ['MonoDGPResumableSampler']
