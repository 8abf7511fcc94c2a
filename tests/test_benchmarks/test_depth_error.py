# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""The depth-error analysis (``analysis/depth_error.py``): boxes moved along
their rays keep their projected centre. (Its AP table on the demo set is
checked with the demo data, in
``tests/test_integration/test_demo_data_metric.py``.)"""
import numpy as np
import torch
from mmdet3d.structures import CameraInstance3DBoxes

from projects.MonoDGP.benchmarks import depth_error


def test_move_along_rays_keeps_the_projected_centre():
    gen = np.random.default_rng(0)
    boxes = np.concatenate([
        gen.uniform([-10, 1, 5], [10, 2, 50], (6, 3)),
        gen.uniform([3, 1.3, 1.5], [5, 1.8, 2], (6, 3)),
        gen.uniform(-3, 3, (6, 1))], 1)
    factors = np.exp(0.1 * gen.standard_normal(6))
    moved = depth_error.move_along_rays(boxes, factors)
    gravity = CameraInstance3DBoxes(torch.from_numpy(boxes)).gravity_center
    moved_gravity = CameraInstance3DBoxes(
        torch.from_numpy(moved)).gravity_center
    # same ray through the camera centre, distance scaled by the factor
    assert np.allclose(moved_gravity.numpy(),
                       gravity.numpy() * factors[:, None])
    assert np.array_equal(moved[:, 3:], boxes[:, 3:])
