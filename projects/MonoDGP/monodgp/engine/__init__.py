# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Training machinery of the plugin (registered in mmdet3d's registries)."""
from .monodgp_adamw import MonoDGPAdamW

__all__ = ['MonoDGPAdamW']
