# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""The bfloat16 inference switch (``model.inference_precision``) and the
float32 parts under any autocast (``precision.py``).

A randomly initialised ResNet-18 MonoDGP on a 128x256 input: bf16 outputs
are float32 and near the fp32 ones, the float32 regions of
``precision.py`` really compute in float32 under autocast, fp32 is
untouched, the inference switch leaves training alone. Under any
autocast (``--amp``'s float16, bfloat16) the head, the matching and the
35 loss terms stay float32: with logits of +-20 they stay finite and give
fp32's matches.
"""
import contextlib
import os
import warnings

import pytest
import torch
from mmdet3d.registry import MODELS

from model_utils import make_batch, model_cfg, set_scope, small_model
from projects.MonoDGP.monodgp import precision
from projects.MonoDGP.monodgp.precision import (BF16, FP32, float32,
                                                to_float32)

HEAD_KEYS = ('cls_scores', 'box6d', 'size_3d', 'heading', 'depth')


@pytest.fixture(scope='module')
def model():
    return small_model().eval()


def _forward(model, precision, num_gts=(0, )):
    model.inference_precision = precision
    try:
        inputs, samples = make_batch(num_gts)
        with torch.no_grad():
            return model._forward(inputs, samples)
    finally:
        model.inference_precision = FP32


def test_unknown_precision_refused():
    set_scope()
    cfg = model_cfg()
    cfg.backbone.depth = 18
    with pytest.raises(ValueError, match='precision must be one of'):
        MODELS.build(dict(cfg, inference_precision='fp16'))


def test_bf16_outputs_float32_and_near_fp32(model):
    fp32 = _forward(model, FP32)
    bf16 = _forward(model, BF16)
    for key in HEAD_KEYS:
        assert bf16[key].dtype == torch.float32, key
        assert torch.isfinite(bf16[key]).all(), key
    # bf16 keeps 8 mantissa bits: close, not equal
    box_diff = (bf16['box6d'] - fp32['box6d']).abs().max()
    assert 0 < box_diff < 0.02
    logit_diff = (bf16['cls_scores'] - fp32['cls_scores']).abs().max()
    assert 0 < logit_diff < 0.2


def test_bf16_runs_the_network_in_bfloat16(model):
    """Convolutions and linear layers see bfloat16; the location
    arithmetic, the deformable sampling and the head see float32."""
    seen = {}

    def hook(name):
        def record(module, args, out):
            seen[name] = out.dtype
        return record

    attn = model.encoder.layers[0].self_attn
    decoder_attn = model.decoder_3d.layers[0].cross_attn
    handles = [
        decoder_attn.value_proj.register_forward_hook(hook('decoder')),
        model.backbone.conv1.register_forward_hook(hook('conv1')),
        attn.value_proj.register_forward_hook(hook('value_proj')),
        attn.sampling_offsets.register_forward_hook(hook('offsets')),
        model.bbox_head.depth_branches[-1].register_forward_hook(
            hook('depth_branch')),
    ]
    original, original_loc = attn.sample, attn.offset_locations

    def sample(*args):
        out = original(*args)
        seen['sampling'] = out.dtype
        return out

    def offset_locations(*args):
        out = original_loc(*args)
        seen['locations'] = out.dtype
        return out

    attn.sample, attn.offset_locations = sample, offset_locations
    try:
        _forward(model, BF16)
    finally:
        attn.sample, attn.offset_locations = original, original_loc
        for handle in handles:
            handle.remove()
    assert seen == dict(conv1=torch.bfloat16, value_proj=torch.bfloat16,
                        offsets=torch.bfloat16, locations=torch.float32,
                        sampling=torch.float32, decoder=torch.float32,
                        depth_branch=torch.float32)


def test_fp32_is_untouched_by_the_switch(model):
    """``'fp32'`` takes no autocast path: two runs are bit-identical and
    ``float32`` is a plain call outside autocast."""
    first, second = _forward(model, FP32), _forward(model, FP32)
    for key in HEAD_KEYS:
        assert torch.equal(first[key], second[key])
    x = torch.ones(2, dtype=torch.bfloat16)
    assert float32(lambda t: t, x) is x  # no cast outside autocast
    with torch.autocast('cpu', dtype=torch.bfloat16):
        assert float32(lambda t: t, x).dtype == torch.float32
    assert to_float32({'a': [x]})['a'][0].dtype == torch.float32


@contextlib.contextmanager
def conv1_dtypes(model):
    """The output dtypes of the backbone's first convolution in the
    block."""
    dtypes = []
    handle = model.backbone.conv1.register_forward_hook(
        lambda m, a, out: dtypes.append(out.dtype))
    try:
        yield dtypes
    finally:
        handle.remove()


def test_inference_switch_leaves_training_fp32(model):
    model.train()
    model.inference_precision = BF16
    try:
        with conv1_dtypes(model) as dtypes:
            inputs, samples = make_batch((2, ))
            losses = model.loss(inputs, samples)
    finally:
        model.inference_precision = FP32
        model.eval()
    assert dtypes == [torch.float32]
    assert all(torch.isfinite(v).all() for v in losses.values())


@pytest.mark.skipif(not os.path.exists('/proc/cpuinfo'),
                    reason='the CPU flags are read from /proc/cpuinfo')
def test_native_bf16_means_the_cpu_flags():
    """AVX-512 alone is not bfloat16 (oneDNN's own check says it is)."""
    with open('/proc/cpuinfo') as f:
        flags = {
            flag
            for line in f if line.startswith('flags')
            for flag in line.split(':', 1)[1].split()
        }
    assert precision.cpu_has_native_bf16() == bool(
        {'avx512_bf16', 'amx_bf16'} & flags)


@pytest.mark.parametrize('native', [True, False])
def test_bf16_warns_where_the_cpu_emulates_it(monkeypatch, native):
    """Without AVX512-BF16 / AMX oneDNN emulates bfloat16 (slower than
    fp32): the switch says so, and stays silent where the CPU has it."""
    monkeypatch.setattr(precision, 'cpu_has_native_bf16', lambda: native)
    precision._warn_emulated_bf16.cache_clear()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter('always')
        for _ in range(3):  # once per process, not per batch
            with precision.autocast(BF16, 'cpu'):
                pass
        with precision.autocast(FP32, 'cpu'):
            pass
    emulated = [w for w in caught
                if issubclass(w.category, precision.EmulatedBF16Warning)]
    assert len(emulated) == (0 if native else 1)


# ------------------------------------------- any autocast: fp32 head
#: Relative tolerance of each loss term under autocast against fp32: the
#: backbone and transformer run in the autocast dtype (bfloat16 keeps 8
#: mantissa bits, float16 11); measured 1.1e-2 and 4e-4 at most.
AUTOCAST_RTOL = {torch.bfloat16: 3e-2, torch.float16: 2e-3}


def cpu_autocasts(dtype) -> bool:
    """Whether CPU autocast runs in ``dtype`` (torch 2.1 has float16 CPU
    autocast refuse or switch itself off)."""
    with warnings.catch_warnings():
        warnings.simplefilter('ignore')
        try:
            with torch.autocast('cpu', dtype=dtype):
                return precision.autocast_dtype('cpu') == dtype
        except RuntimeError:
            return False


@pytest.fixture(scope='module')
def confident_model():
    """A model whose class logits are exactly +-20 (the confident logits
    where half precision breaks the focal loss and its match cost) and
    whose boxes come from the parameters alone (the reference chain, with
    the box branches' last weights zeroed): the matches then depend on
    nothing the autocast dtype changes. Dropout off."""
    model = small_model(seed=1)
    for module in model.modules():
        if isinstance(module, torch.nn.Dropout):
            module.p = 0.
        elif isinstance(module, torch.nn.MultiheadAttention):
            module.dropout = 0.
    head = model.bbox_head
    with torch.no_grad():
        for cls_branch, reg_branch in zip(head.cls_branches,
                                          head.reg_branches):
            cls_branch.weight.zero_()
            cls_branch.bias.copy_(torch.tensor([20., -20., 20.]))
            reg_branch.layers[-1].weight.zero_()
    return model.train()


def _losses_and_matches(model, dtype=None, bypass_fp32_head=False):
    """One step's loss terms, every layer's matches and the gradients,
    under CPU autocast to ``dtype`` (None: none). ``bypass_fp32_head``
    calls the head's loss directly, as the model did before it kept the
    head in float32."""
    head, matches = model.bbox_head, []

    def assign(layers, targets, num_groups):
        found = type(head).assign(head, layers, targets, num_groups)
        matches.extend([t.clone() for t in layer] for layer in found)
        return found

    head.assign = assign
    inputs, samples = make_batch((3, 1), (64, 128))
    context = contextlib.nullcontext() if dtype is None else torch.autocast(
        'cpu', dtype=dtype)
    try:
        model.zero_grad()
        with context:
            if bypass_fp32_head:
                losses = head.loss(
                    model.forward_features(inputs['imgs'], samples), samples)
            else:
                losses = model.loss(inputs, samples)
        sum(losses.values()).backward()
    finally:
        del head.assign
    grads = [p.grad for p in model.parameters() if p.grad is not None]
    return {k: v.detach() for k, v in losses.items()}, matches, grads


@pytest.mark.parametrize('dtype', [torch.bfloat16, torch.float16])
def test_head_matcher_and_losses_stay_fp32_under_autocast(
        confident_model, dtype):
    if not cpu_autocasts(dtype):
        pytest.skip(f'this torch has no CPU autocast to {dtype}')
    ref, ref_matches, _ = _losses_and_matches(confident_model)
    losses, matches, grads = _losses_and_matches(confident_model, dtype)
    assert losses.keys() == ref.keys() and len(losses) == 35
    for key, value in losses.items():
        assert value.dtype == torch.float32 and torch.isfinite(value), key
        assert float(value) == pytest.approx(
            float(ref[key]), rel=AUTOCAST_RTOL[dtype], abs=1e-6), key
    # the network really ran in the low precision: not bit-identical
    assert any(float(losses[k]) != float(ref[k]) for k in ref)
    assert len(matches) == len(ref_matches) == 6
    for layer, ref_layer in zip(matches, ref_matches):
        assert all(torch.equal(a, b) for a, b in zip(layer, ref_layer))
    assert grads and all(torch.isfinite(g).all() for g in grads)


def test_half_precision_head_would_mismatch(confident_model):
    """Guard: a head under float16 autocast (what the model did before)
    gets other matches and loss terms several times off: the focal
    match cost's eps of 1e-8 underflows and its log goes infinite."""
    if not cpu_autocasts(torch.float16):
        pytest.skip('this torch has no CPU autocast to float16')
    ref, ref_matches, _ = _losses_and_matches(confident_model)
    losses, matches, _ = _losses_and_matches(
        confident_model, torch.float16, bypass_fp32_head=True)
    assert any(not torch.equal(a, b) for layer, ref_layer in
               zip(matches, ref_matches) for a, b in zip(layer, ref_layer))
    assert max(abs(float(losses[k]) / float(ref[k]) - 1) for k in ref) > 1
