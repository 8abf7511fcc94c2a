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
from typing import Callable, Iterable, Optional, Tuple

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
            beta1, beta2 = group['betas']
            for param in group['params']:
                if param.grad is None:
                    continue
                if param.grad.is_sparse:
                    raise RuntimeError('MonoDGPAdamW does not support '
                                       'sparse gradients')
                self._update(param, group, beta1, beta2)
        return loss

    def _update(self, param: torch.Tensor, group: dict, beta1: float,
                beta2: float) -> None:
        """The official update of one parameter."""
        grad = param.grad
        state = self.state[param]
        if not state:
            state['step'] = 0
            state['exp_avg'] = torch.zeros_like(param)
            state['exp_avg_sq'] = torch.zeros_like(param)
            if group['amsgrad']:
                state['max_exp_avg_sq'] = torch.zeros_like(param)
        exp_avg, exp_avg_sq = state['exp_avg'], state['exp_avg_sq']
        state['step'] += 1
        exp_avg.mul_(beta1).add_(grad, alpha=1 - beta1)
        exp_avg_sq.mul_(beta2).addcmul_(grad, grad, value=1 - beta2)
        if group['amsgrad']:
            torch.maximum(state['max_exp_avg_sq'], exp_avg_sq,
                          out=state['max_exp_avg_sq'])
            denom = state['max_exp_avg_sq'].sqrt().add_(group['eps'])
        else:
            denom = exp_avg_sq.sqrt().add_(group['eps'])
        bias_correction1 = 1 - beta1**state['step']
        bias_correction2 = 1 - beta2**state['step']
        step_size = group['lr'] * math.sqrt(bias_correction2) / \
            bias_correction1
        update = param.mul(group['weight_decay']).addcdiv_(exp_avg, denom)
        param.add_(update, alpha=-step_size)
