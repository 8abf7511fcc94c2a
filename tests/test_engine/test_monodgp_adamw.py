# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""MonoDGPAdamW: the official AdamW's update, written out by hand (the
parity test in tests/parity compares it with the official class itself)."""
import math

import pytest
import torch
from mmdet3d.registry import OPTIMIZERS

import projects.MonoDGP.monodgp  # noqa: F401
from projects.MonoDGP.monodgp import MonoDGPAdamW

LR, WD, EPS, BETAS = 2e-4, 1e-4, 1e-8, (0.9, 0.999)


def hand_steps(p, grads, wd=WD):
    """The official formulas, step by step, in float64."""
    m = v = 0.0
    for t, g in enumerate(grads, 1):
        m = BETAS[0] * m + (1 - BETAS[0]) * g
        v = BETAS[1] * v + (1 - BETAS[1]) * g * g
        step_size = LR * math.sqrt(1 - BETAS[1]**t) / (1 - BETAS[0]**t)
        p = p - step_size * (wd * p + m / (math.sqrt(v) + EPS))
    return p


def test_update_is_the_official_formula():
    grads = [0.3, -0.1, 0.05, 1e-9]
    param = torch.nn.Parameter(torch.tensor([0.7], dtype=torch.float64))
    opt = MonoDGPAdamW([param], lr=LR, weight_decay=WD, eps=EPS)
    for g in grads:
        param.grad = torch.tensor([g], dtype=torch.float64)
        opt.step()
    assert float(param) == pytest.approx(hand_steps(0.7, grads), rel=1e-14)
    assert opt.state[param]['step'] == len(grads)  # a plain int


def test_differs_from_torch_adamw_and_is_registered():
    param = torch.nn.Parameter(torch.tensor([0.7], dtype=torch.float64))
    twin = torch.nn.Parameter(param.detach().clone())
    ours = OPTIMIZERS.build(
        dict(type='MonoDGPAdamW', params=[param], lr=LR, weight_decay=0.5))
    torch_adamw = torch.optim.AdamW([twin], lr=LR, weight_decay=0.5)
    param.grad = twin.grad = torch.tensor([0.3], dtype=torch.float64)
    ours.step()
    torch_adamw.step()
    assert float(param) == pytest.approx(
        hand_steps(0.7, [0.3], wd=0.5), rel=1e-14)
    # torch decouples the decay (lr * wd * p), the official scales it by
    # sqrt(1 - beta2) / (1 - beta1) = 0.32 at step 1
    assert abs(float(param) - float(twin)) == pytest.approx(
        LR * 0.5 * 0.7 * (1 - math.sqrt(1e-3) / 0.1), rel=1e-3)


def test_amsgrad_and_no_grad():
    param = torch.nn.Parameter(torch.ones(3))
    frozen = torch.nn.Parameter(torch.ones(3))
    opt = MonoDGPAdamW([param, frozen], amsgrad=True)
    for g in (1.0, 0.1):
        param.grad = torch.full((3, ), g)
        opt.step()
    assert (opt.state[param]['max_exp_avg_sq'] >=
            opt.state[param]['exp_avg_sq']).all()
    assert torch.equal(frozen, torch.ones(3)) and frozen not in opt.state


@torch.no_grad()
def _official_loop(params, group, states):
    """The official per-parameter update (its operation order), in place."""
    beta1, beta2 = group['betas']
    for param in params:
        if param.grad is None:
            continue
        state = states.setdefault(param, dict(
            step=0, exp_avg=torch.zeros_like(param),
            exp_avg_sq=torch.zeros_like(param)))
        state['step'] += 1
        exp_avg, exp_avg_sq = state['exp_avg'], state['exp_avg_sq']
        exp_avg.mul_(beta1).add_(param.grad, alpha=1 - beta1)
        exp_avg_sq.mul_(beta2).addcmul_(param.grad, param.grad,
                                        value=1 - beta2)
        denom = exp_avg_sq.sqrt().add_(group['eps'])
        step_size = group['lr'] * math.sqrt(1 - beta2**state['step']) / (
            1 - beta1**state['step'])
        update = param.mul(group['weight_decay']).addcdiv_(exp_avg, denom)
        param.add_(update, alpha=-step_size)


def test_multi_tensor_step_equals_the_official_loop_bitwise():
    """float32 parameters of several shapes; one without a gradient in
    some steps (so the group's parameters are at different steps)."""
    gen = torch.Generator().manual_seed(0)
    shapes = [(64, 32), (32, ), (3, 3, 8, 8), (1, ), (257, )]
    ours = [torch.nn.Parameter(torch.randn(s, generator=gen))
            for s in shapes]
    loop = [torch.nn.Parameter(p.detach().clone()) for p in ours]
    opt = MonoDGPAdamW(ours, lr=LR, weight_decay=WD, eps=EPS)
    group, states = dict(lr=LR, betas=BETAS, eps=EPS, weight_decay=WD), {}
    for step in range(6):
        for i, (a, b) in enumerate(zip(ours, loop)):
            if i == 3 and step % 2:
                a.grad = b.grad = None
                continue
            grad = torch.randn(a.shape, generator=gen) * 10**-(step % 4)
            a.grad, b.grad = grad.clone(), grad.clone()
        opt.step()
        _official_loop(loop, group, states)
        for a, b in zip(ours, loop):
            assert torch.equal(a, b)
    assert opt.state[ours[3]]['step'] == 3 and opt.state[ours[0]]['step'] == 6
