# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""The box-aware sampling box of
``layers/box_aware_deformable_attention.py`` and, in the same test, the
reference refinement of ``layers/monodgp_layers.py``."""
import torch

import projects.MonoDGP.monodgp  # noqa: F401
from projects.MonoDGP.monodgp.layers import (box6d_to_sampling_box,
                                             refine_reference)


def test_box_aware_sampling_and_refinement():
    ref6 = torch.tensor([[[0.5, 0.4, 0.1, 0.3, 0.05, 0.15]]])
    assert torch.allclose(box6d_to_sampling_box(ref6),
                          torch.tensor([[[0.5, 0.4, 0.4, 0.2]]]))
    delta = torch.zeros(1, 1, 6)
    assert torch.allclose(refine_reference(delta, ref6), ref6, atol=1e-6)
    ref2 = torch.tensor([[[0.25, 0.75]]])
    out = refine_reference(delta, ref2)
    assert torch.allclose(out[..., :2], ref2, atol=1e-6)
    assert torch.allclose(out[..., 2:], torch.full((1, 1, 4), 0.5))
