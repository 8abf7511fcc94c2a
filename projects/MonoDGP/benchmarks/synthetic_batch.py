# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Synthetic batches of monocular 3D detectors.

A normalised random image tensor ``{'imgs': (B, 3, H, W)}`` and
:class:`Det3DDataSample` s whose metainfo carries what the MonoDGP, SMOKE,
PGD and MonoFlex heads read (``cam2img``, ``trans_mat``, ``affine_aug``,
``scale_factor``, ``pad_shape``, ...) plus, for training, random car-like
ground truth (3D and 2D boxes, the region mask).
"""
import numpy as np
import torch

__all__ = ['P2', 'ORI_SHAPE', 'HEATMAP_STRIDE', 'camera', 'trans_mat_stride',
           'make_samples', 'make_batch']

#: KITTI P2 of the 1242x375 camera, scaled to the input by ``camera``.
P2 = np.array([[721.5377, 0.0, 609.5593, 44.85728],
               [0.0, 721.5377, 172.854, 0.2163791],
               [0.0, 0.0, 1.0, 0.002745884], [0.0, 0.0, 0.0, 1.0]])
ORI_SHAPE = (375, 1242)
#: output stride of the centre-heatmap heads (SMOKE, MonoFlex)
HEATMAP_STRIDE = 4


def camera(shape):
    """KITTI P2 scaled to an input of ``shape`` (h, w)."""
    cam = P2.copy()
    cam[0] *= shape[1] / ORI_SHAPE[1]
    cam[1] *= shape[0] / ORI_SHAPE[0]
    return cam


def _gt_fields(num_gts, shape, gen):
    """Random car-like ground truth inside an image of ``shape``."""
    from mmdet3d.structures import CameraInstance3DBoxes
    from mmengine.structures import InstanceData
    h, w = shape
    cx = torch.rand(num_gts, generator=gen) * 0.6 + 0.2
    cy = torch.rand(num_gts, generator=gen) * 0.2 + 0.5
    half = torch.rand(num_gts, 2, generator=gen) * 0.05 + 0.03
    boxes = torch.stack([cx - half[:, 0], cy - half[:, 1], cx + half[:, 0],
                         cy + half[:, 1]], -1) * torch.tensor([w, h, w, h])
    depth = torch.rand(num_gts, generator=gen) * 30 + 10
    cam = camera(shape)
    x = (cx * w - cam[0, 2]) * depth / cam[0, 0]
    locs = torch.stack([x, torch.full_like(x, 1.65), depth], -1)
    dims = torch.tensor([3.9, 1.56, 1.6]).repeat(num_gts, 1)
    ry = (torch.rand(num_gts, generator=gen) * 2 - 1) * np.pi
    labels = torch.full((num_gts, ), 2, dtype=torch.long)  # Car
    gt_3d = InstanceData(
        bboxes_3d=CameraInstance3DBoxes(torch.cat([locs, dims, ry[:, None]],
                                                  -1)),
        labels_3d=labels,
        centers_2d=torch.stack([cx * w, cy * h], -1),
        depths=depth,
        alphas=ry - torch.atan2(locs[:, 0], locs[:, 2]))
    gt_2d = InstanceData(bboxes=boxes, labels=labels.clone())
    mask = torch.zeros(h, w, dtype=torch.bool)
    for x1, y1, x2, y2 in boxes.long().tolist():
        mask[y1:y2, x1:x2] = True
    return gt_3d, gt_2d, mask


def trans_mat_stride(model) -> int:
    """The stride of the ``trans_mat`` that ``model`` reads: 1 for MonoDGP
    (original -> input pixels; the synthetic original is the input),
    :data:`HEATMAP_STRIDE` for the centre-heatmap heads (image -> heatmap)."""
    from projects.MonoDGP.monodgp.monodgp import MonoDGP
    return 1 if isinstance(model, MonoDGP) else HEATMAP_STRIDE


def make_samples(batch, shape, num_gts=0, seed=0,
                 trans_mat_stride=HEATMAP_STRIDE):
    """Data samples with the metainfo (and ground truth) the heads read.

    Args:
        batch (int): Number of samples.
        shape (tuple[int]): Network input ``(h, w)``; no padding.
        num_gts (int): Ground-truth objects per sample (0 for inference).
        seed (int): Seed of the random ground truth.
        trans_mat_stride (int): ``trans_mat`` is ``diag(1 / stride, 1 /
            stride, 1)`` (see :func:`trans_mat_stride`).

    Returns:
        list[Det3DDataSample]: The samples.
    """
    from mmdet3d.structures import CameraInstance3DBoxes, Det3DDataSample
    gen = torch.Generator().manual_seed(seed)
    shape = tuple(shape)
    samples = []
    for i in range(batch):
        sample = Det3DDataSample()
        sample.set_metainfo(
            dict(
                cam2img=camera(shape).tolist(),
                ori_shape=shape,
                img_shape=shape,
                pad_shape=shape,
                batch_input_shape=shape,
                scale_factor=np.ones(2, dtype=np.float32),
                # SMOKE's AffineResize(down_ratio=4): image -> heatmap;
                # MonoDGPAffineResize: original -> input pixels
                trans_mat=np.diag([1 / trans_mat_stride, 1 / trans_mat_stride,
                                   1.0]).astype(np.float32),
                affine_aug=False,
                flip=False,
                box_type_3d=CameraInstance3DBoxes,
                sample_idx=i))
        if num_gts:
            gt_3d, gt_2d, mask = _gt_fields(num_gts, shape, gen)
            sample.gt_instances_3d = gt_3d
            sample.gt_instances = gt_2d
            sample.gt_region_mask = mask
        samples.append(sample)
    return samples


def make_batch(batch, shape, num_gts=0, device='cpu', seed=0,
               trans_mat_stride=HEATMAP_STRIDE):
    """``({'imgs': tensor}, samples)`` on ``device`` (arguments as
    :func:`make_samples`)."""
    gen = torch.Generator().manual_seed(seed)
    imgs = torch.randn(batch, 3, *shape, generator=gen).to(device)
    samples = make_samples(batch, shape, num_gts, seed, trans_mat_stride)
    samples = [sample.to(device) for sample in samples]
    return dict(imgs=imgs), samples
