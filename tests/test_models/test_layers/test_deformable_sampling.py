# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""The sparse CPU deformable-attention sampler against mmcv's fallback."""
import pytest
import torch
from mmcv.ops import MultiScaleDeformableAttention
from mmcv.ops.multi_scale_deform_attn import \
    multi_scale_deformable_attn_pytorch

from projects.MonoDGP.monodgp.layers import (
    MonoDGPBoxAwareDeformableAttention, multi_scale_deformable_attn_sparse,
    sparse_deformable_sampling)

SAMPLERS = pytest.mark.parametrize(
    'sampler', [multi_scale_deformable_attn_sparse], ids=['sparse'])

SHAPES = torch.tensor([[6, 10], [3, 5], [2, 3]])


def _inputs(dtype, bs=2, num_heads=3, head_dims=4, num_queries=7,
            num_points=2, seed=0):
    gen = torch.Generator().manual_seed(seed)
    num_keys = int((SHAPES[:, 0] * SHAPES[:, 1]).sum())
    num_levels = len(SHAPES)
    value = torch.randn(bs, num_keys, num_heads, head_dims, generator=gen,
                        dtype=dtype)
    # locations partly outside [0, 1]: zero padding must match
    locations = torch.rand(bs, num_queries, num_heads, num_levels,
                           num_points, 2, generator=gen, dtype=dtype)
    locations = locations * 1.4 - 0.2
    weights = torch.rand(bs, num_queries, num_heads, num_levels, num_points,
                         generator=gen, dtype=dtype)
    return [t.requires_grad_() for t in (value, locations, weights)]


def _outputs_and_grads(fn, inputs):
    value, locations, weights = inputs
    out = fn(value, SHAPES, locations, weights)
    grad_out = torch.linspace(-1, 1, out.numel(), dtype=out.dtype).view_as(
        out)
    grads = torch.autograd.grad((out * grad_out).sum(), inputs)
    return out, grads


@SAMPLERS
def test_matches_mmcv_fallback_in_float64(sampler):
    inputs = _inputs(torch.float64)
    ref, ref_grads = _outputs_and_grads(multi_scale_deformable_attn_pytorch,
                                        inputs)
    out, grads = _outputs_and_grads(sampler, inputs)
    assert out.shape == ref.shape == (2, 7, 3 * 4)
    torch.testing.assert_close(out, ref, rtol=0, atol=1e-12)
    for name, grad, ref_grad in zip(('value', 'locations', 'weights'), grads,
                                    ref_grads):
        torch.testing.assert_close(
            grad, ref_grad, rtol=0, atol=1e-10, msg=f'grad of {name}')


def test_padded_value_leaves_no_memory_unwritten():
    """The padded map starts empty: under torch's deterministic mode empty
    memory is NaN, so a border left unwritten would reach the output."""
    deterministic = torch.are_deterministic_algorithms_enabled()
    torch.use_deterministic_algorithms(True)
    try:
        test_matches_mmcv_fallback_in_float64(
            multi_scale_deformable_attn_sparse)
    finally:
        torch.use_deterministic_algorithms(deterministic)


def test_gradcheck():
    inputs = _inputs(torch.float64, bs=1, num_queries=3)
    assert torch.autograd.gradcheck(
        lambda v, loc, w: multi_scale_deformable_attn_sparse(v, SHAPES, loc,
                                                             w), inputs)


def test_int32_and_int64_index_paths_agree(monkeypatch):
    inputs = _inputs(torch.float32)
    out32 = multi_scale_deformable_attn_sparse(inputs[0], SHAPES, *inputs[1:])
    # force the int64 CSR indices used for very large batches
    monkeypatch.setattr(sparse_deformable_sampling, '_INT32_LIMIT', 1)
    out64 = multi_scale_deformable_attn_sparse(inputs[0], SHAPES, *inputs[1:])
    torch.testing.assert_close(out32, out64)
    ref = multi_scale_deformable_attn_pytorch(inputs[0], SHAPES, *inputs[1:])
    torch.testing.assert_close(out32, ref, rtol=1e-5, atol=1e-5)


@SAMPLERS
def test_far_outside_and_edge_locations_match_mmcv(sampler):
    """Corners just inside, on and far beyond every border, exactly, and
    the gradients of value and weights (the sparse sampler's backward
    shifts each corner's product within its level and sample)."""
    value, _, weights = _inputs(torch.float64, bs=2, num_queries=9)
    coords = torch.tensor([-3.0, -0.2, -1e-9, 0.0, 0.03, 0.5, 0.97, 1.0,
                           1.2, 4.0], dtype=torch.float64)
    gen = torch.Generator().manual_seed(1)
    pick = torch.randint(0, len(coords), (*weights.shape, 2), generator=gen)
    locations = coords[pick]

    def outputs_and_grads(fn):
        out = fn(value, SHAPES, locations, weights)
        grad_out = torch.linspace(-1, 1, out.numel(),
                                  dtype=out.dtype).view_as(out)
        return out, torch.autograd.grad((out * grad_out).sum(),
                                        (value, weights))

    ref, ref_grads = outputs_and_grads(multi_scale_deformable_attn_pytorch)
    out, grads = outputs_and_grads(sampler)
    torch.testing.assert_close(out, ref, rtol=0, atol=1e-12)
    for name, grad, ref_grad in zip(('value', 'weights'), grads, ref_grads):
        torch.testing.assert_close(
            grad, ref_grad, rtol=0, atol=1e-10, msg=f'grad of {name}')


@pytest.mark.parametrize('ref_dims', [2, 4, 6])
@pytest.mark.parametrize('batch_first', [True, False])
@pytest.mark.parametrize('padded', [False, True], ids=['', 'padded'])
def test_attention_module_same_with_either_sampler(ref_dims, batch_first,
                                                   padded):
    """Both samplers in the module, with and without a key padding
    mask."""
    torch.manual_seed(0)
    attn = MonoDGPBoxAwareDeformableAttention(
        embed_dims=16, num_heads=2, num_levels=3, num_points=2,
        batch_first=batch_first, dropout=0.0).eval()
    with torch.no_grad():  # non-trivial offsets
        attn.sampling_offsets.weight.normal_(0, 0.5)
    num_keys = int((SHAPES[:, 0] * SHAPES[:, 1]).sum())
    query = torch.randn(2, 5, 16)
    value = torch.randn(2, num_keys, 16)
    if not batch_first:
        query, value = query.transpose(0, 1), value.transpose(0, 1)
    reference = torch.rand(2, 5, 3, ref_dims) * 0.5 + 0.25
    kwargs = dict(
        query=query, value=value, reference_points=reference,
        spatial_shapes=SHAPES,
        level_start_index=torch.tensor([0, 60, 75]))
    if padded:  # the last columns of the first level, in one sample
        mask = torch.zeros(2, num_keys, dtype=torch.bool)
        mask[1, :60].view(6, 10)[:, 7:] = True
        kwargs['key_padding_mask'] = mask
    out_sparse = attn(**kwargs)
    attn.cpu_sampler = 'grid_sample'
    out_grid = attn(**kwargs)
    assert out_sparse.shape == query.shape
    torch.testing.assert_close(out_sparse, out_grid, rtol=1e-5, atol=1e-5)
    if padded:  # the mask changes the result
        del kwargs['key_padding_mask']
        assert not torch.allclose(out_grid, attn(**kwargs), atol=1e-3)
        kwargs['key_padding_mask'] = mask
    if ref_dims in (2, 4):  # mmcv's own module on mmcv's references
        mmcv_attn = MultiScaleDeformableAttention(
            embed_dims=16, num_heads=2, num_levels=3, num_points=2,
            batch_first=batch_first, dropout=0.0).eval()
        mmcv_attn.load_state_dict(attn.state_dict())
        torch.testing.assert_close(out_grid, mmcv_attn(**kwargs))


@SAMPLERS
def test_non_finite_locations_propagate_like_mmcv(sampler):
    value, locations, weights = (t.detach() for t in _inputs(torch.float32))
    locations[0, 1, 0, 0, 0, 0] = float('nan')
    locations[1, 2, 1, 1, 0, 1] = float('inf')
    ref = multi_scale_deformable_attn_pytorch(value, SHAPES, locations,
                                              weights)
    out = sampler(value, SHAPES, locations, weights)
    assert torch.equal(torch.isnan(out), torch.isnan(ref))
    finite = ~torch.isnan(ref)
    torch.testing.assert_close(out[finite], ref[finite], rtol=1e-5,
                               atol=1e-5)


def test_unknown_sampler_is_an_error():
    with pytest.raises(ValueError, match='cpu_sampler'):
        MonoDGPBoxAwareDeformableAttention(
            embed_dims=16, num_heads=2, cpu_sampler='cuda')
