# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""The AdamW of the official MonoDGP code.

The official ``lib/helpers/optimizer_helper.py`` (https://github.com/
PuFanqi23/MonoDGP) trains with its own AdamW, which differs from
``torch.optim.AdamW`` (mmengine's ``AdamW``) in two places:

- ``eps`` is added to ``sqrt(v)`` before the bias correction: the update is
  ``step_size * m / (sqrt(v) + eps)`` with ``step_size = lr * sqrt(1 -
  beta2^t) / (1 - beta1^t)``; torch divides by ``sqrt(v / (1 - beta2^t)) +
  eps``;
- the weight decay is part of that update, ``p -= step_size * (wd * p + m
  / (sqrt(v) + eps))``, so it is scaled by ``sqrt(1 - beta2^t) / (1 -
  beta1^t)`` (0.32 at step 1, about 1 after a few thousand steps); torch
  decouples it as ``p -= lr * wd * p``.

:class:`MonoDGPAdamW` computes exactly that, with the official operation
order (so that float rounding agrees too). ``amsgrad`` is supported as in
the official class.
"""
import math
from typing import Callable, Iterable, List, Optional, Tuple

import torch
from mmdet3d.registry import OPTIMIZERS
from torch.optim import Optimizer

__all__ = ['MonoDGPAdamW']


@OPTIMIZERS.register_module()
class MonoDGPAdamW(Optimizer):
    """AdamW as the official MonoDGP code (see the module docstring).

    Args:
        params (Iterable): Parameters or parameter groups.
        lr (float): Learning rate. Defaults to 1e-3.
        betas (tuple[float, float]): Averaging coefficients of the first
            and second moments. Defaults to (0.9, 0.999).
        eps (float): Added to ``sqrt(v)``. Defaults to 1e-8.
        weight_decay (float): Decay, scaled like the step. Defaults to 0.
        amsgrad (bool): Use the maximum of the second moments. Defaults to
            False.
    """

    def __init__(self,
                 params: Iterable,
                 lr: float = 1e-3,
                 betas: Tuple[float, float] = (0.9, 0.999),
                 eps: float = 1e-8,
                 weight_decay: float = 0.,
                 amsgrad: bool = False) -> None:
        if lr < 0 or eps < 0 or not all(0 <= b < 1 for b in betas):
            raise ValueError(f'invalid lr={lr}, eps={eps} or betas={betas}')
        super().__init__(
            params,
            dict(lr=lr, betas=betas, eps=eps, weight_decay=weight_decay,
                 amsgrad=amsgrad))

    def __setstate__(self, state: dict) -> None:
        super().__setstate__(state)
        for group in self.param_groups:
            group.setdefault('amsgrad', False)

    @torch.no_grad()
    def step(self, closure: Optional[Callable] = None):
        """One update of every parameter that has a gradient.

        The parameters of a group that are at the same step are updated
        together by multi-tensor (``torch._foreach_*``) operations: the
        same element-wise operations in the same order as the official
        per-parameter loop, a few kernel launches per group instead of a
        dozen per parameter.

        Args:
            closure (callable, optional): Re-evaluates the model and
                returns the loss.

        Returns:
            The closure's loss, or None.
        """
        loss = None
        if closure is not None:
            with torch.enable_grad():
                loss = closure()
        for group in self.param_groups:
            by_step = {}
            for param in group['params']:
                if param.grad is None:
                    continue
                if param.grad.is_sparse:
                    raise RuntimeError('MonoDGPAdamW does not support '
                                       'sparse gradients')
                state = self._state_of(param, group)
                state['step'] += 1
                by_step.setdefault(state['step'], []).append(param)
            for step, params in by_step.items():
                self._update(params, group, step)
        return loss

    def _state_of(self, param: torch.Tensor, group: dict) -> dict:
        """The moments of ``param``, made at its first step."""
        state = self.state[param]
        if not state:
            state['step'] = 0
            state['exp_avg'] = torch.zeros_like(param)
            state['exp_avg_sq'] = torch.zeros_like(param)
            if group['amsgrad']:
                state['max_exp_avg_sq'] = torch.zeros_like(param)
        return state

    def _update(self, params: List[torch.Tensor], group: dict,
                step: int) -> None:
        """The official update of ``params``, all at ``step``."""
        beta1, beta2 = group['betas']
        grads = [p.grad for p in params]
        states = [self.state[p] for p in params]
        exp_avgs = [s['exp_avg'] for s in states]
        exp_avg_sqs = [s['exp_avg_sq'] for s in states]
        torch._foreach_mul_(exp_avgs, beta1)
        torch._foreach_add_(exp_avgs, grads, alpha=1 - beta1)
        torch._foreach_mul_(exp_avg_sqs, beta2)
        torch._foreach_addcmul_(exp_avg_sqs, grads, grads, value=1 - beta2)
        if group['amsgrad']:
            max_sqs = [s['max_exp_avg_sq'] for s in states]
            torch._foreach_maximum_(max_sqs, exp_avg_sqs)
            denom = torch._foreach_sqrt(max_sqs)
        else:
            denom = torch._foreach_sqrt(exp_avg_sqs)
        torch._foreach_add_(denom, group['eps'])
        bias_correction1 = 1 - beta1**step
        bias_correction2 = 1 - beta2**step
        step_size = group['lr'] * math.sqrt(bias_correction2) / \
            bias_correction1
        update = torch._foreach_mul(params, group['weight_decay'])
        torch._foreach_addcdiv_(update, exp_avgs, denom)
        torch._foreach_add_(params, update, alpha=-step_size)
