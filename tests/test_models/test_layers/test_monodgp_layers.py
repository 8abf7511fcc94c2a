# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""The decoder layers' group self-attention mask
(``layers/monodgp_layers.py``)."""
import torch

import projects.MonoDGP.monodgp  # noqa: F401
from projects.MonoDGP.monodgp.layers import group_self_attn_mask


def test_group_attention_mask():
    mask = group_self_attn_mask(6, 3, torch.device('cpu'))
    assert mask.tolist()[0] == [False, False, False, True, True, True]
    assert mask.tolist()[4] == [True, True, True, False, False, False]
