# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""The LID depth bins (``depth_bins.py``): values and indices."""
import torch

import projects.MonoDGP.monodgp  # noqa: F401
from projects.MonoDGP.monodgp.depth_bins import (lid_bin_indices,
                                                 lid_bin_values)


def test_lid_bins():
    values = lid_bin_values(80, 1e-3, 60.)
    assert values.shape == (81, ) and values[-1] == 60.
    # just above each bin centre maps back to its own index; 0 (background)
    # and > 60 fall in the extra bin
    assert torch.equal(
        lid_bin_indices(values[:80] * 1.0001 + 1e-5, 80, 1e-3, 60.),
        torch.arange(80))
    assert lid_bin_indices(torch.tensor([0., 75.]), 80, 1e-3, 60.).tolist() \
        == [80, 80]
