# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""The angle wrap of MonoDGP (targets, flips, decoding, demo labels)."""
import math

__all__ = ['wrap_angle']


def wrap_angle(angle):
    """Wrap angles once into [-pi, pi], as the official code does.

    ``angle - 2pi`` where ``angle > pi``, ``angle + 2pi`` where ``angle <
    -pi``, else ``angle`` unchanged (bit for bit): one period at most, for
    sums of two angles. Unlike mmdet3d's ``limit_period`` ([-pi, pi)), +pi
    stays +pi.

    Args:
        angle (float | np.ndarray | torch.Tensor): Angles in (-3pi, 3pi).

    Returns:
        The type of ``angle``.
    """
    angle = angle - 2 * math.pi * (angle > math.pi)
    return angle + 2 * math.pi * (angle < -math.pi)
