# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Shared helpers of the comparisons with the official code
(``tests/parity/``): official objects as the plugin's data samples, the
names of its loss terms and parameters on the plugin side."""
from typing import Optional

import numpy as np
import torch
from mmdet3d.structures import CameraInstance3DBoxes, Det3DDataSample
from mmengine.structures import InstanceData

from projects.MonoDGP.monodgp.official_checkpoint import (convert_state_dict,
                                                          resolve_key)

#: Official class id -> plugin label (Pedestrian, Car, Cyclist ->
#: mmdet3d's Pedestrian, Cyclist, Car).
PLUGIN_LABEL = {0: 0, 1: 2, 2: 1}
#: Official loss name -> plugin loss name.
LOSS_NAMES = {
    'loss_ce': 'loss_cls', 'loss_bbox': 'loss_bbox', 'loss_giou': 'loss_iou',
    'loss_center': 'loss_center', 'loss_dim': 'loss_dim',
    'loss_angle': 'loss_heading', 'loss_depth': 'loss_depth',
    'loss_depth_map': 'loss_depth_map', 'loss_region': 'loss_region'
}
#: Official matcher calls (2D layers 0-2, last 3D layer, 3D layers 0-1) ->
#: the plugin's layers of ``MonoDGPHead.assign`` (3D layers 0-2, then 2D).
MATCH_ORDER = (3, 4, 5, 2, 0, 1)


def plugin_samples(objects: list, cam2img, ori_shape, input_shape) -> list:
    """Per image, the official objects (network-input pixels: ``label``,
    ``box2d``, ``center_3d``, ``depth``, ``size_3d`` (h, w, l), ``alpha``,
    ``obj_region``) as the plugin's training data sample."""
    samples = []
    for i, obj in enumerate(objects):
        matrix = np.eye(4)
        matrix[:3] = np.asarray(cam2img)[:3]
        sample = Det3DDataSample()
        sample.set_metainfo(dict(
            cam2img=matrix.tolist(), ori_shape=tuple(ori_shape),
            img_shape=tuple(input_shape),
            batch_input_shape=tuple(input_shape),
            pad_shape=tuple(input_shape), box_type_3d=CameraInstance3DBoxes,
            sample_idx=i))
        labels = torch.tensor([PLUGIN_LABEL[int(v)] for v in obj['label']],
                              dtype=torch.long)
        h, w, length = obj['size_3d'].float().unbind(-1)
        depth = obj['depth'].float()
        zeros = torch.zeros_like(depth)
        sample.gt_instances_3d = InstanceData(
            bboxes_3d=CameraInstance3DBoxes(
                torch.stack([zeros, zeros, depth, length, h, w, zeros], -1)),
            labels_3d=labels,
            centers_2d=obj['center_3d'].float(),
            depths=depth,
            alphas=obj['alpha'].float())
        sample.gt_instances = InstanceData(
            bboxes=obj['box2d'].float(), labels=labels)
        sample.gt_region_mask = obj['obj_region']
        samples.append(sample)
    return samples


def no_dropout(model: torch.nn.Module) -> None:
    for module in model.modules():
        if isinstance(module, torch.nn.Dropout):
            module.p = 0.0
        elif isinstance(module, torch.nn.MultiheadAttention):
            module.dropout = 0.0


def plugin_key(official_key: str) -> Optional[str]:
    """The plugin key of an official one (a duplicate name of the shared
    ``bbox_embed`` resolves through its original); None for the official
    parameters that the plugin does not build (never used)."""
    kind, target = resolve_key(official_key)
    if kind == 'duplicate':
        kind, target = resolve_key(target)
    return target if kind == 'mapped' else None


def to_plugin(values: dict, official_state: dict, reference: dict) -> dict:
    """Official per-parameter tensors -> plugin keys (class rows
    permuted), for the keys present in ``values``."""
    full = {}
    for key, value in official_state.items():
        kind, target = resolve_key(key)
        original = target if kind == 'duplicate' else key
        full[key] = values.get(key, values.get(original,
                                               torch.zeros_like(value)))
    converted = convert_state_dict(full, reference)
    keys = {plugin_key(k) for k in values} - {None}
    return {k: converted[k] for k in keys}


def plugin_loss_name(official: str) -> str:
    for suffix, prefix in [(f'_inter_{i}', f'd2d{i}.') for i in range(3)] + \
            [(f'_{i}', f'd{i}.') for i in range(2)]:
        if official.endswith(suffix):
            return prefix + LOSS_NAMES[official[:-len(suffix)]]
    return LOSS_NAMES[official]


def same_matches(official: list, plugin: list, counts) -> bool:
    """Whether the official matcher calls (per image: query and target
    indices) are the plugin's layers' matches (batch, query, batch-wide
    target indices), in :data:`MATCH_ORDER`."""
    if len(official) != len(plugin):
        return False
    for off_call, index in zip(official, MATCH_ORDER):
        batch_idx, query_idx, target_idx = plugin[index]
        offset = 0
        for image, (queries, targets) in enumerate(off_call):
            mine = batch_idx == image
            pairs = set(zip(query_idx[mine].tolist(),
                            (target_idx[mine] - offset).tolist()))
            if pairs != set(zip(queries.tolist(), targets.tolist())):
                return False
            offset += counts[image]
    return True
