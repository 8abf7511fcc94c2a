# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Official side of ``tests/parity/test_train_step_parity.py``: one training
step of the official model, criterion and optimizer.

    python train_step.py BATCH WEIGHTS OUT

BATCH (``torch.save``, written by the test): ``img`` (bs, 3, 384, 1280)
normalised, ``calib`` (bs, 3, 4), ``img_sizes`` (bs, 2) as (W, H), and per
image ``objects``: a dict of float64 tensors in network-input pixels,
``label`` (official class ids), ``box2d`` (n, 4) xyxy, ``center_3d`` (n, 2)
projected 3D centre, ``depth``, ``size_3d`` (n, 3) as (h, w, l), ``alpha``,
and ``obj_region`` (384, 1280) bool. The targets are encoded here as the
official ``KITTI_Dataset.__getitem__`` encodes them (then filtered as
``Trainer.prepare_targets`` does), with the official ``angle2class``.

WEIGHTS: a golden file of
``tools/analysis_tools/compare_official_outputs.py``; its ``state_dict`` is
loaded. Dropout is switched off.

OUT (``torch.save``): ``losses`` (the weighted terms of ``SetCriterion``),
``grads`` and ``after`` (per parameter name, every name of a shared
parameter), ``matches`` (per matcher call, per image: query and target
indices), ``no_decay`` (names in the optimizer's decay-0 group) and
``num_boxes``.
"""
import sys

import numpy as np
import official_env
import torch
from lib.datasets.utils import angle2class
from lib.helpers.optimizer_helper import build_optimizer
from torch import nn

#: Network input (W, H) of the official dataset (``self.resolution``).
RESOLUTION = np.array([1280, 384], dtype=np.float32)


def encode_targets(objects: dict, calib: torch.Tensor,
                   resolution: np.ndarray = RESOLUTION) -> dict:
    """One image's targets as the official dataset + ``prepare_targets``
    (``resolution``: the network input (W, H))."""
    n = len(objects['label'])
    boxes = np.zeros((n, 4), np.float32)
    boxes_3d = np.zeros((n, 6), np.float32)
    heading_bin = np.zeros((n, 1), np.int64)
    heading_res = np.zeros((n, 1), np.float32)
    for i in range(n):
        bbox_2d = objects['box2d'][i].astype(np.float32)
        center_2d = np.array([(bbox_2d[0] + bbox_2d[2]) / 2,
                              (bbox_2d[1] + bbox_2d[3]) / 2], np.float32)
        size_2d = np.array([bbox_2d[2] - bbox_2d[0],
                            bbox_2d[3] - bbox_2d[1]], np.float32)
        corner = bbox_2d.copy()
        corner[0:2] = bbox_2d[0:2] / resolution
        corner[2:4] = bbox_2d[2:4] / resolution
        center_3d = objects['center_3d'][i].astype(np.float32) / resolution
        boxes[i] = (*(center_2d / resolution), *(size_2d / resolution))
        boxes_3d[i] = (center_3d[0], center_3d[1], center_3d[0] - corner[0],
                       corner[2] - center_3d[0], center_3d[1] - corner[1],
                       corner[3] - center_3d[1])
        heading_bin[i], heading_res[i] = angle2class(objects['alpha'][i])
    return dict(
        labels=torch.from_numpy(objects['label'].astype(np.int8)),
        boxes=torch.from_numpy(boxes),
        boxes_3d=torch.from_numpy(boxes_3d),
        calibs=calib.expand(n, 3, 4).clone(),
        depth=torch.from_numpy(objects['depth'].astype(np.float32)[:, None]),
        size_3d=torch.from_numpy(objects['size_3d'].astype(np.float32)),
        heading_bin=torch.from_numpy(heading_bin),
        heading_res=torch.from_numpy(heading_res),
        obj_region=torch.from_numpy(objects['obj_region']))


def no_dropout(model: nn.Module) -> None:
    """Dropout probabilities 0 (``nn.Dropout`` and attention modules)."""
    for module in model.modules():
        if isinstance(module, nn.Dropout):
            module.p = 0.0
        elif isinstance(module, nn.MultiheadAttention):
            module.dropout = 0.0


def record_matches(criterion) -> list:
    """Store every result of the criterion's matcher, in call order."""
    calls = []

    def recorded(module, args, kwargs, indices):
        calls.append([(torch.as_tensor(q).long(), torch.as_tensor(t).long())
                      for q, t in indices])

    criterion.matcher.register_forward_hook(recorded, with_kwargs=True)
    return calls


def main(batch_path: str, weights_path: str, out_path: str) -> None:
    cfg, model, criterion = official_env.harness.build()
    golden = torch.load(weights_path, map_location='cpu', weights_only=True)
    model.load_state_dict(golden['state_dict'])
    no_dropout(model)
    model.train()
    criterion.train()
    batch = torch.load(batch_path, weights_only=True)
    targets = [
        encode_targets({k: v.numpy() for k, v in objects.items()},
                       batch['calib'][i])
        for i, objects in enumerate(batch['objects'])
    ]
    matches = record_matches(criterion)
    outputs = model(batch['img'], batch['calib'], targets, batch['img_sizes'],
                    dn_args=None)
    terms = criterion(outputs, targets, None)
    weights = criterion.weight_dict
    losses = {k: terms[k] * weights[k] for k in terms if k in weights}
    optimizer = build_optimizer(cfg['optimizer'], model)
    optimizer.zero_grad()
    sum(losses.values()).backward()
    named = list(model.named_parameters(remove_duplicate=False))
    grads = {n: p.grad.detach().clone() for n, p in named
             if p.grad is not None}
    optimizer.step()
    names_of = {}
    for name, param in named:
        names_of.setdefault(id(param), []).append(name)
    no_decay = [
        name for group in optimizer.param_groups
        if group['weight_decay'] == 0 for param in group['params']
        for name in names_of[id(param)]
    ]
    torch.save(
        dict(
            losses={k: v.detach() for k, v in losses.items()},
            grads=grads,
            after={n: p.detach().clone() for n, p in named},
            matches=matches,
            no_decay=no_decay,
            num_boxes=sum(len(t['labels']) for t in targets) *
            criterion.group_num), out_path)


if __name__ == '__main__':
    main(*sys.argv[1:4])
