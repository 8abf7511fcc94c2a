# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Checks of a model on an accelerator: mmcv's compiled kernel is called,
the outputs equal the CPU's, training steps give finite losses."""
import copy

import torch

from .model_calls import (build_optim_wrapper, network_forward,
                          output_tensors, train_step)
from .synthetic_batch import make_batch, trans_mat_stride

__all__ = ['KernelCalls', 'compare_outputs', 'train_iterations']


class KernelCalls:
    """Counts calls of mmcv's compiled deformable-attention function
    (``count``) in a ``with`` block."""

    def __enter__(self):
        from mmcv.ops import multi_scale_deform_attn as msda
        self._cls = msda.MultiScaleDeformableAttnFunction
        self._forward = self._cls.forward
        self.count = 0

        def counted(ctx, *args, **kwargs):
            self.count += 1
            return self._forward(ctx, *args, **kwargs)

        self._cls.forward = staticmethod(counted)
        return self

    def __exit__(self, *exc):
        self._cls.forward = staticmethod(self._forward)
        return False


def compare_outputs(model, device, shape, seed=0):
    """Max |diff| and max relative diff of every network output, CPU vs
    ``device``, for the same weights and image.

    Args:
        model (nn.Module): The detector, on ``device``.
        device (str): Where ``model`` runs.
        shape (tuple[int]): Input ``(h, w)`` of the batch of 1.
        seed (int): Seed of the random image.

    Returns:
        tuple: (list of per-output dicts: ``output``, ``shape``,
        ``max_abs``, ``max_rel``, ``finite``; kernel call count on
        ``device``).
    """
    reference = copy.deepcopy(model).cpu().eval()
    model.eval()
    inputs, samples = make_batch(1, shape, 0, 'cpu', seed,
                                 trans_mat_stride(model))
    with torch.no_grad():
        expected = output_tensors(network_forward(reference, inputs, samples))
        inputs_dev = dict(imgs=inputs['imgs'].to(device))
        samples_dev = [s.to(device) for s in samples]
        with KernelCalls() as calls:
            actual = output_tensors(
                network_forward(model, inputs_dev, samples_dev))
    rows = []
    for i, (exp, act) in enumerate(zip(expected, actual)):
        diff = (act.cpu().double() - exp.double()).abs()
        scale = exp.double().abs().max().clamp(min=1e-12)
        rows.append(
            dict(output=i, shape=list(exp.shape),
                 max_abs=float(diff.max()) if diff.numel() else 0.,
                 max_rel=float(diff.max() / scale) if diff.numel() else 0.,
                 finite=bool(torch.isfinite(act).all())))
    return rows, calls.count


def train_iterations(model, cfg, device, shape, iters, batch, num_gts=4):
    """Losses of ``iters`` training steps on random ground truth
    (``num_gts`` objects per image; step ``i`` draws batch seed ``i``)."""
    model.train()
    optim_wrapper = build_optim_wrapper(model, cfg)
    losses = []
    for step in range(iters):
        inputs, samples = make_batch(batch, shape, num_gts, device, step,
                                     trans_mat_stride(model))
        losses.append(
            float(train_step(model, optim_wrapper, inputs, samples)))
    return losses
