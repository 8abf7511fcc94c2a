# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Refuse, in a run, a checkpoint that does not belong to the model.

:class:`MonoDGPCheckpointMatchHook` runs :func:`check_checkpoint_matches` in
``after_load_checkpoint``, which mmengine calls before it copies the
weights, for both ``load_from`` and ``resume``.
"""
import os.path as osp
from typing import Any, Optional

from mmdet3d.registry import HOOKS
from mmengine.hooks import Hook
from mmengine.model import is_model_wrapper

from ..checkpoint_match import check_checkpoint_matches

__all__ = ['MonoDGPCheckpointMatchHook']


@HOOKS.register_module()
class MonoDGPCheckpointMatchHook(Hook):
    """Run :func:`check_checkpoint_matches` on every loaded checkpoint.

    Args:
        min_ratio (float): See :func:`check_checkpoint_matches`.
    """

    priority = 'VERY_HIGH'

    def __init__(self, min_ratio: float = 0.5) -> None:
        self.min_ratio = min_ratio

    def after_load_checkpoint(self, runner, checkpoint: Any) -> None:
        """Check the checkpoint before mmengine copies its weights."""
        model = runner.model.module if is_model_wrapper(
            runner.model) else runner.model
        check_checkpoint_matches(model, checkpoint, self._filename(runner),
                                 self.min_ratio)

    @staticmethod
    def _filename(runner) -> str:
        name: Optional[str] = runner._load_from
        if name is None:
            last = osp.join(runner.work_dir, 'last_checkpoint')
            if osp.isfile(last):
                with open(last) as f:
                    name = f.read().strip()
        return name or '<checkpoint>'
