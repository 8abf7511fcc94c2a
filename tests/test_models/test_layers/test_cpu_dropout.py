# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Dropout with PCG64 masks on CPU (``layers/cpu_dropout.py``) and the
explicit attention path of ``AttentionOutputOnly`` that uses it."""
import copy

import pytest
import torch
import torch.nn.functional as F
from mmcv.cnn.bricks.transformer import FFN, MultiheadAttention
from torch import nn

import projects.MonoDGP.monodgp  # noqa: F401
from projects.MonoDGP.monodgp.layers import (AttentionOutputOnly,
                                             PCG64Dropout, keep_mask,
                                             use_cpu_dropout)
from projects.MonoDGP.monodgp.layers import cpu_dropout

from model_utils import make_batch, small_model


def test_keep_mask_rate_scale_and_seed():
    torch.manual_seed(0)
    mask, scale = keep_mask((1 << 20, ), 0.1)
    torch.manual_seed(0)
    again, _ = keep_mask((1 << 20, ), 0.1)
    other, _ = keep_mask((1 << 20, ), 0.1)
    assert mask.dtype == torch.bool and torch.equal(mask, again)
    assert not torch.equal(mask, other)
    assert scale == 2**32 / 3865470566  # round(0.9 * 2**32) kept
    # the kept fraction's standard error here is 3e-4
    assert abs(mask.float().mean().item() - 0.9) < 3e-3
    with pytest.raises(ValueError, match='2\\*\\*-32'):
        keep_mask((4, ), 1e-11)


def test_dropout_keeps_the_expectation_and_masks_the_gradient():
    torch.manual_seed(1)
    x = torch.full((1 << 20, ), 2.0, requires_grad=True)
    y = cpu_dropout.dropout(x, 0.1, True)
    scale = 2**32 / 3865470566
    kept = y != 0
    assert torch.equal(y[kept], torch.full_like(y[kept], 2 * scale))
    assert abs(y.mean().item() - 2.0) < 6e-3
    y.sum().backward()
    assert torch.equal(x.grad, kept * scale)
    assert cpu_dropout.dropout(x, 0.1, False) is x


def test_torch_masks_are_torch_dropout():
    x = torch.randn(1000)
    torch.manual_seed(2)
    ours = cpu_dropout.dropout(x, 0.1, True, masks='torch')
    torch.manual_seed(2)
    assert torch.equal(ours, F.dropout(x, 0.1, True))


def _attention_pair(batch_first):
    torch.manual_seed(3)
    ref = nn.MultiheadAttention(16, 4, dropout=0.0, batch_first=batch_first)
    for param in ref.parameters():  # nonzero biases, so a swap shows
        nn.init.normal_(param, std=0.3)
    ours = copy.deepcopy(ref)
    ours.__class__ = AttentionOutputOnly
    ours.dropout, ours.cpu_dropout = 0.1, 'pcg64'
    return ref.train(), ours.train()


@pytest.mark.parametrize('batch_first', [False, True])
@pytest.mark.parametrize('float_masks', [False, True])
def test_explicit_attention_matches_torch(monkeypatch, batch_first,
                                          float_masks):
    """With every probability kept, the explicit path is torch's
    attention: outputs and gradients, with both kinds of mask."""
    monkeypatch.setattr(cpu_dropout, 'keep_mask',
                        lambda shape, p: (torch.ones(shape, dtype=bool), 1.0))
    ref, ours = _attention_pair(batch_first)
    num_queries, num_keys, bs = 6, 5, 2
    attn_mask = torch.zeros(num_queries, num_keys, dtype=torch.bool)
    attn_mask[:3, 3:] = True
    padding = torch.zeros(bs, num_keys, dtype=torch.bool)
    padding[1, -2:] = True
    if float_masks:  # and the attention mask per sample and head
        attn_mask = torch.zeros(attn_mask.shape).masked_fill(
            attn_mask, float('-inf')).repeat(bs * 4, 1, 1)
        attn_mask[5, 0, 0] = float('-inf')
        padding = torch.zeros(padding.shape).masked_fill(
            padding, float('-inf'))
    shape = (bs, num_queries, 16) if batch_first else (num_queries, bs, 16)
    query = torch.randn(shape, requires_grad=True)
    key = torch.randn(shape[:-2] + (num_keys, 16) if batch_first else
                      (num_keys, bs, 16))
    outputs, grads = [], []
    for module in (ref, ours):
        out = module(query, key, key + 1, key_padding_mask=padding,
                     attn_mask=attn_mask, need_weights=False)[0]
        out.pow(2).sum().backward()
        outputs.append(out)
        grads.append(
            [query.grad.clone()] +
            [p.grad.clone() for p in module.parameters()])
        query.grad = None
    assert ours.training and ours.dropout > 0  # the explicit path ran
    torch.testing.assert_close(outputs[1], outputs[0], rtol=1e-5, atol=1e-5)
    for got, want in zip(grads[1], grads[0]):
        torch.testing.assert_close(got, want, rtol=1e-4, atol=1e-4)


def test_explicit_attention_scales_the_kept_probabilities(monkeypatch):
    """A given mask and scale: torch's per-head probabilities, masked and
    scaled, times torch's value projection."""
    ref, ours = _attention_pair(False)
    bs, heads, num_queries, num_keys = 2, 4, 6, 5
    keep = torch.rand(bs, heads, num_queries, num_keys,
                      generator=torch.Generator().manual_seed(5)) > 0.3
    monkeypatch.setattr(cpu_dropout, 'keep_mask',
                        lambda shape, p: (keep.view(shape), 1.7))
    query = torch.randn(num_queries, bs, 16)
    key = torch.randn(num_keys, bs, 16)
    out = ours(query, key, key + 1)[0]
    with torch.no_grad():
        _, probs = ref.eval()(query, key, key + 1, need_weights=True,
                              average_attn_weights=False)
        weight, bias = (x.chunk(3)[2]
                        for x in (ref.in_proj_weight, ref.in_proj_bias))
        v = F.linear(key + 1, weight, bias).view(num_keys, bs, heads,
                                                 -1).permute(1, 2, 0, 3)
        per_head = torch.matmul(probs * keep * 1.7, v)
        expected = ref.out_proj(per_head.permute(2, 0, 1, 3).reshape(
            num_queries, bs, 16))
    torch.testing.assert_close(out, expected, rtol=1e-5, atol=1e-5)


def test_explicit_attention_drops_probabilities():
    _, ours = _attention_pair(False)
    query = torch.randn(40, 2, 16)
    torch.manual_seed(4)
    first = ours(query, query, query)[0]
    torch.manual_seed(4)
    assert torch.equal(ours(query, query, query)[0], first)
    with torch.no_grad():
        assert not torch.allclose(first, ours.eval()(query, query, query)[0])


def test_switch_swaps_dropout_layers_and_attention():
    layers = nn.ModuleList([
        MultiheadAttention(16, 4, attn_drop=0.1, proj_drop=0.1),
        FFN(16, 32, ffn_drop=0.1)
    ])
    layers[0].attn.__class__ = AttentionOutputOnly
    keys = list(layers.state_dict())
    drops = [m for m in layers.modules() if isinstance(m, nn.Dropout)]
    classes = [type(m) for m in drops]  # nn.Dropout and mmcv's Dropout
    assert len(set(classes)) == 2
    use_cpu_dropout(layers, 'pcg64')
    assert len(drops) == 4 and all(type(m) is PCG64Dropout for m in drops)
    assert layers[0].attn.cpu_dropout == 'pcg64'
    assert list(layers.state_dict()) == keys
    use_cpu_dropout(layers, 'torch')
    assert [type(m) for m in drops] == classes
    assert layers[0].attn.cpu_dropout == 'torch'
    with pytest.raises(ValueError, match='cpu_dropout'):
        use_cpu_dropout(layers, 'mt19937')


def test_model_uses_pcg64_masks_by_default(monkeypatch):
    model = small_model()
    drops = [m for m in model.modules() if isinstance(m, nn.Dropout)]
    attentions = [
        m for m in model.modules() if isinstance(m, nn.MultiheadAttention)
    ]
    assert drops and all(type(m) is PCG64Dropout for m in drops)
    assert attentions and all(
        type(m) is AttentionOutputOnly and m.cpu_dropout == 'pcg64'
        for m in attentions)
    shapes = []
    monkeypatch.setattr(
        cpu_dropout, 'keep_mask', lambda shape, p: shapes.append(shape) or
        keep_mask(shape, p))
    inputs, samples = make_batch((2, 1), (64, 128))
    losses = model.loss(inputs, samples)
    sum(losses.values()).backward()
    # attention probabilities (bs, heads, queries, keys) of the depth
    # encoder (4 x 8 keys), the decoders' self-attention (550 queries of
    # 11 groups) and the depth cross-attention
    assert {(2, 8, 32, 32), (2, 8, 550, 550),
            (2, 8, 550, 32)} <= set(map(tuple, shapes))
    assert all(
        torch.isfinite(p.grad).all() for p in model.parameters()
        if p.grad is not None)
