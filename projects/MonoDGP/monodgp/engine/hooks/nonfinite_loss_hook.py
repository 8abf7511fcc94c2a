# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Stop (or skip) a training step whose loss is NaN or inf.

Where the check sits: mmengine's ``BaseModel.train_step`` runs
``parse_losses`` and then ``optim_wrapper.update_params(loss)``, which does
backward and ``optimizer.step()``; ``after_train_iter`` hooks only see the
log vars after the weights were updated. :class:`MonoDGPNonFiniteLossHook`
therefore wraps, for the duration of ``runner.train()``, two bound methods
of the runner's own objects:

- ``model.parse_losses``: remembers the per-term log vars of the step;
- ``optim_wrapper.update_params``: checks the summed loss right *before*
  backward and, when it is not finite, raises :class:`NonFiniteLossError`
  naming the non-finite terms and the iteration, or (``skip=True``) zeroes
  the gradients, skips backward and ``step()`` and logs a warning.

Compared with a custom ``OptimWrapper`` (which sees only the summed loss) or
an override of the detector's ``train_step``, the hook names every term,
needs no model change and composes with ``AmpOptimWrapper`` (``--amp``).
"""
import logging
import math
from typing import Dict, List, Optional

import torch
from mmdet3d.registry import HOOKS
from mmengine.dist import all_reduce, get_world_size
from mmengine.hooks import Hook
from mmengine.logging import print_log
from mmengine.model import is_model_wrapper

__all__ = ['NonFiniteLossError', 'MonoDGPNonFiniteLossHook', 'nonfinite_terms']


class NonFiniteLossError(FloatingPointError):
    """The loss of a training step is NaN or inf."""


def nonfinite_terms(log_vars: Optional[Dict]) -> Dict[str, float]:
    """The loss terms of ``log_vars`` whose value is NaN or inf.

    Args:
        log_vars (dict, optional): Log vars of ``parse_losses``.

    Returns:
        dict[str, float]: ``{name: value}`` of the non-finite terms, the
        summed ``loss`` left out.
    """
    bad = {}
    for name, value in (log_vars or {}).items():
        if name == 'loss' or 'loss' not in name:
            continue
        value = float(torch.as_tensor(value).detach().float().sum())
        if not math.isfinite(value):
            bad[name] = value
    return bad


@HOOKS.register_module()
class MonoDGPNonFiniteLossHook(Hook):
    """Check the loss for NaN / inf before the optimizer step.

    Args:
        skip (bool): If True, a non-finite step is skipped (gradients zeroed,
            no backward, no ``optimizer.step()``; the log vars keep the
            non-finite values) and a warning is logged. If False, training
            stops with :class:`NonFiniteLossError`. Defaults to False.
        max_skips (int, optional): With ``skip=True``, stop anyway once this
            many steps were skipped. Defaults to None (no limit).
    """

    priority = 'VERY_HIGH'

    def __init__(self, skip: bool = False,
                 max_skips: Optional[int] = None) -> None:
        self.skip = skip
        self.max_skips = max_skips
        self.skipped_iters: List[int] = []
        self._runner = None
        self._log_vars: Optional[Dict] = None
        self._patched: list = []

    def before_train(self, runner) -> None:
        """Wrap ``parse_losses`` and ``update_params`` of the runner."""
        self._runner = runner
        model = runner.model.module if is_model_wrapper(
            runner.model) else runner.model
        self._patch(model, 'parse_losses', self._wrap_parse(model))
        optim_wrapper = runner.optim_wrapper
        self._patch(optim_wrapper, 'update_params',
                    self._wrap_update(optim_wrapper))

    def after_train(self, runner) -> None:
        """Put the wrapped methods back."""
        for obj, name in self._patched:
            obj.__dict__.pop(name, None)
        self._patched = []

    def _patch(self, obj, name: str, func) -> None:
        setattr(obj, name, func)
        self._patched.append((obj, name))

    def _wrap_parse(self, model):
        parse = type(model).parse_losses.__get__(model)

        def parse_losses(losses):
            loss, log_vars = parse(losses)
            self._log_vars = log_vars
            return loss, log_vars

        return parse_losses

    def _wrap_update(self, optim_wrapper):
        update = type(optim_wrapper).update_params.__get__(optim_wrapper)

        def update_params(loss, *args, **kwargs):
            if self._is_finite(loss):
                return update(loss, *args, **kwargs)
            return self._on_nonfinite(optim_wrapper, loss)

        return update_params

    def _is_finite(self, loss: torch.Tensor) -> bool:
        logged = (self._log_vars or {}).get('loss')
        if isinstance(logged, float):  # on the host already (MonoDGP's)
            flag = torch.tensor(float(not math.isfinite(logged)))
        else:
            flag = torch.as_tensor(
                float(not torch.isfinite(loss.detach()).all()),
                device=loss.device)
        if get_world_size() > 1:  # every rank must skip or stop together
            all_reduce(flag, op='max')
        return not bool(flag)

    def _message(self, loss: torch.Tensor) -> str:
        runner = self._runner
        terms = nonfinite_terms(self._log_vars)
        named = ', '.join(f'{k}={v}' for k, v in terms.items()) or (
            f'loss={float(loss.detach().float().sum())} (no single term '
            'is non-finite on this rank)')
        return (f'Non-finite loss at iteration {runner.iter + 1} '
                f'(runner.iter={runner.iter}, epoch {runner.epoch + 1}): '
                f'{named}')

    def _on_nonfinite(self, optim_wrapper, loss: torch.Tensor) -> None:
        message = self._message(loss)
        too_many = (self.max_skips is not None
                    and len(self.skipped_iters) >= self.max_skips)
        if not self.skip or too_many:
            raise NonFiniteLossError(
                f'{message}. Training stopped before backward and the '
                'optimizer step, so the weights are not corrupted; set '
                '`custom_hooks=[dict(type="MonoDGPNonFiniteLossHook", '
                'skip=True)]` '
                'to skip such steps instead.')
        optim_wrapper.zero_grad()
        self.skipped_iters.append(self._runner.iter)
        print_log(f'{message}. Step skipped: no backward, no optimizer '
                  f'step ({len(self.skipped_iters)} skipped so far).',
                  logger='current', level=logging.WARNING)
