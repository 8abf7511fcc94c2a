# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""MonoDGPMultiheadAttention (``layers/output_only_attention.py``): mmcv's
module with the same parameters, initial values and random stream, the
same output, no attention maps, and masks under bfloat16 autocast."""
import torch
from mmcv.cnn.bricks.transformer import MultiheadAttention

from projects.MonoDGP.monodgp.layers import (AttentionOutputOnly,
                                             MonoDGPMultiheadAttention)

ARGS = dict(embed_dims=16, num_heads=4, dropout=0.0, batch_first=True)


def test_same_parameters_and_random_stream_as_mmcv():
    torch.manual_seed(3)
    ours = MonoDGPMultiheadAttention(**ARGS)
    after_ours = torch.rand(3)
    torch.manual_seed(3)
    theirs = MultiheadAttention(**ARGS)
    after_theirs = torch.rand(3)
    assert torch.equal(after_ours, after_theirs)  # no extra draw
    assert isinstance(ours.attn, AttentionOutputOnly)
    assert type(theirs.attn) is torch.nn.MultiheadAttention
    assert ours.state_dict().keys() == theirs.state_dict().keys()
    for key, value in theirs.state_dict().items():
        assert torch.equal(ours.state_dict()[key], value), key


def test_same_output_without_the_attention_maps():
    torch.manual_seed(0)
    ours = MonoDGPMultiheadAttention(**ARGS).eval()
    theirs = MultiheadAttention(**ARGS).eval()
    theirs.load_state_dict(ours.state_dict())
    query, key = torch.randn(2, 5, 16), torch.randn(2, 7, 16)
    mask = torch.zeros(2, 7, dtype=torch.bool)
    mask[1, 4:] = True
    kwargs = dict(query=query, key=key, value=key, key_padding_mask=mask)
    torch.testing.assert_close(ours(**kwargs), theirs(**kwargs), rtol=1e-5,
                               atol=1e-6)
    out, weights = ours.attn(query.transpose(0, 1), key.transpose(0, 1),
                             key.transpose(0, 1), key_padding_mask=mask,
                             need_weights=True)
    assert weights is None and out.shape == (5, 2, 16)


def test_padding_mask_under_bf16_autocast():
    """The float masks torch builds follow the autocast dtype (torch 2.1's
    fused kernel refuses a float32 mask beside bfloat16 queries)."""
    torch.manual_seed(0)
    attn = MonoDGPMultiheadAttention(**ARGS).eval()
    query = torch.randn(2, 5, 16)
    mask = torch.zeros(2, 5, dtype=torch.bool)
    mask[0, 3:] = True
    with torch.autocast('cpu', dtype=torch.bfloat16):
        out = attn(query=query, key_padding_mask=mask)
    reference = attn(query=query, key_padding_mask=mask)
    # bfloat16 attention, float32 residual: close to float32, not equal
    assert not torch.equal(out, reference)
    torch.testing.assert_close(out, reference, rtol=0.05, atol=0.05)
