# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""mmengine's runner with checkpoints that cannot run code.

mmengine 0.10.7 reads ``load_from`` / ``resume`` with ``torch.load`` and
torch's default ``weights_only`` (False before torch 2.6, True after, which
then refuses mmengine's own checkpoints), and writes ``HistoryBuffer`` and
numpy objects into every checkpoint. :class:`MonoDGPRunner` changes exactly
that, for the runs that use it (``runner_type='mmdet3d.MonoDGPRunner'`` in
the plugin's configs; the plugin's tools use it for every config):

- local checkpoints are read by :func:`load_checkpoint_file`: weights only,
  with the allow-list of :data:`CHECKPOINT_GLOBALS`, whatever the torch
  version; ``trust_checkpoint=True`` in the config (``--trust-checkpoint``
  of the tools) reads a trusted file with the full pickle instead;
- checkpoints are written weights-only (:func:`to_weights_only`, after
  every hook's ``before_save_checkpoint``) and turned back on load;
- in a distributed run, every rank's RNG state goes into the checkpoint
  (``meta['rng_state']``, a list by rank), so that each rank of a resumed
  run continues its own random stream (``MonoDGPMidEpochResumeHook``).
  mmengine's ``save_checkpoint`` runs on rank 0 only; every rank calls it,
  so the states are gathered there first.

Remote checkpoints (``scheme://``) still go through mmengine's loaders.
"""
import copy
import inspect
import os.path as osp
from typing import Callable, Union

from mmdet3d.registry import RUNNERS
from mmengine.dist import all_gather_object, get_world_size
from mmengine.model import is_model_wrapper
from mmengine.runner import Runner
from mmengine.runner.checkpoint import (_load_checkpoint,
                                        _load_checkpoint_to_model)

from .checkpoint_loader import (from_weights_only, load_checkpoint_file,
                                to_weights_only)
from .rng_state import RNG_KEY, get_rng_state

__all__ = ['MonoDGPRunner', 'describe_checkpoint']

#: Checkpoint keys written as they are (tensors only).
TENSOR_KEYS = ('state_dict', )


def describe_checkpoint(checkpoint: dict, filename: str) -> str:
    """Which checkpoint of which run ``filename`` is, from its contents.

    The official numbers are the best of one evaluation per epoch, 1-2 AP
    above the last epoch's, so a reported number should say whether it is
    a best (``save_best`` of mmengine's ``CheckpointHook``) or a last
    checkpoint.

    Args:
        checkpoint (dict): The loaded checkpoint.
        filename (str): Its file.

    Returns:
        str: e.g. ``"work/best_..._epoch_188.pth (epoch 188, iteration
        ...; the best checkpoint of its run: 22.5000)"``.
    """
    meta = checkpoint.get('meta') or {}
    if 'official_epoch' in meta:
        return (f'{filename} (converted official checkpoint of epoch '
                f'{meta["official_epoch"]}, best result '
                f'{meta.get("official_best_result")} at epoch '
                f'{meta.get("official_best_epoch")})')
    info = (checkpoint.get('message_hub') or {}).get('runtime_info') or {}
    where = f'epoch {meta.get("epoch", "?")}, ' \
        f'iteration {meta.get("iter", "?")}'
    best, score = info.get('best_ckpt'), info.get('best_score')
    if best is None:
        return f'{filename} ({where})'
    if osp.basename(str(best)) == osp.basename(str(filename)):
        return f'{filename} ({where}; the best checkpoint of its run: ' \
               f'{float(score):.4f})'
    return (f'{filename} ({where}; not the best of its run, which was '
            f'{osp.basename(str(best))}: {float(score):.4f})')


@RUNNERS.register_module()
class MonoDGPRunner(Runner):
    """``mmengine.runner.Runner`` with weights-only checkpoints.

    Args:
        *args, **kwargs: As :class:`mmengine.runner.Runner`.
        trust_checkpoint (bool): Read local checkpoints with the full pickle
            (runs their code; only for files you trust). Defaults to False.
    """

    def __init__(self, *args, trust_checkpoint: bool = False,
                 **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.trust_checkpoint = trust_checkpoint
        self.checkpoint_provenance = None

    @classmethod
    def from_cfg(cls, cfg) -> 'MonoDGPRunner':
        """Build from a config; ``cfg.trust_checkpoint`` (default False)
        is read besides mmengine's keys."""
        runner = super().from_cfg(cfg)
        runner.trust_checkpoint = bool(cfg.get('trust_checkpoint', False))
        return runner

    def load_checkpoint(self,
                        filename: str,
                        map_location: Union[str, Callable] = 'cpu',
                        strict: bool = False,
                        revise_keys: list = [(r'^module.', '')]):
        """mmengine's ``load_checkpoint`` reading through
        :func:`load_checkpoint_file` (same arguments and hooks)."""
        if '://' in str(filename):
            checkpoint = _load_checkpoint(filename, map_location=map_location)
        else:
            checkpoint = load_checkpoint_file(
                filename, map_location, trusted=self.trust_checkpoint)
        checkpoint = from_weights_only(checkpoint)
        self.call_hook('after_load_checkpoint', checkpoint=checkpoint)
        model = self.model.module if is_model_wrapper(
            self.model) else self.model
        checkpoint = _load_checkpoint_to_model(
            model, checkpoint, strict, revise_keys=copy.copy(revise_keys))
        self._has_loaded = True
        self.checkpoint_provenance = describe_checkpoint(checkpoint, filename)
        self.logger.info(f'Load checkpoint from {self.checkpoint_provenance}')
        return checkpoint

    def save_checkpoint(self, *args, **kwargs) -> None:
        """mmengine's ``save_checkpoint`` (same arguments; rank 0 writes),
        with every rank's RNG state in ``meta`` when distributed."""
        if get_world_size() > 1:
            call = inspect.signature(Runner.save_checkpoint).bind(
                self, *args, **kwargs)
            meta = dict(call.arguments.get('meta') or {})
            meta[RNG_KEY] = all_gather_object(get_rng_state())
            call.arguments['meta'] = meta
            args, kwargs = call.args[1:], call.kwargs
        super().save_checkpoint(*args, **kwargs)

    def call_hook(self, fn_name: str, **kwargs) -> None:
        """Call the hooks; a checkpoint about to be saved is then made
        weights-only (every hook has written its part by then)."""
        super().call_hook(fn_name, **kwargs)
        if fn_name == 'before_save_checkpoint':
            checkpoint = kwargs['checkpoint']
            for key in list(checkpoint):
                if key not in TENSOR_KEYS:
                    checkpoint[key] = to_weights_only(checkpoint[key])
