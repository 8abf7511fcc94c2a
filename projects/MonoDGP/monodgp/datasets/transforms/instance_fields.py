# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""The per-instance keys of a MonoDGP pipeline ``results`` dict.

Every transform that drops or adds objects (:class:`Mixup3D`, the object
filters) goes through :func:`select_instances` / :func:`concat_instances`,
so all per-instance arrays stay aligned. Keys that are absent are skipped.
"""
from typing import Dict

import numpy as np
import torch
from mmdet3d.structures import BaseInstance3DBoxes

__all__ = [
    'INSTANCE_KEYS', 'MIX_PARTNER_KEY', 'num_instances', 'select_instances',
    'concat_instances'
]

#: Key of the per-instance bool array that marks Mixup3D partner objects.
MIX_PARTNER_KEY = 'mix_partner'

#: Keys whose first dimension indexes the objects of the sample.
INSTANCE_KEYS = ('gt_bboxes', 'gt_bboxes_labels', 'gt_bboxes_3d',
                 'gt_labels_3d', 'centers_2d', 'depths', 'truncated',
                 'occluded', 'alphas', MIX_PARTNER_KEY)


def num_instances(results: dict) -> int:
    """Number of objects in ``results`` (length of ``gt_labels_3d``).

    Args:
        results (dict): Pipeline results.

    Returns:
        int: Object count.
    """
    return len(results['gt_labels_3d'])


def select_instances(results: dict, keep: np.ndarray) -> dict:
    """Keep the objects where ``keep`` is True, in every per-instance key.

    Args:
        results (dict): Pipeline results, modified in place.
        keep (np.ndarray): Bool mask of shape (num_objs, ).

    Returns:
        dict: ``results``.
    """
    keep = np.asarray(keep, dtype=bool)
    for key in INSTANCE_KEYS:
        if key not in results:
            continue
        value = results[key]
        if isinstance(value, BaseInstance3DBoxes):
            results[key] = value[torch.from_numpy(keep)]
        else:
            results[key] = value[keep]
    return results


def concat_instances(first: dict, second: dict) -> Dict[str, object]:
    """Concatenate the objects of two samples, ``first`` before ``second``.

    Per-instance keys must be present in both dicts or in neither.

    Args:
        first (dict): Pipeline results of the main sample.
        second (dict): Pipeline results of the other sample.

    Returns:
        dict: Per-instance key -> concatenated array / boxes.

    Raises:
        KeyError: If a per-instance key is in only one of the dicts.
    """
    merged = {}
    for key in INSTANCE_KEYS:
        if (key in first) != (key in second):
            raise KeyError(f'per-instance key {key!r} is in only one of the '
                           'two samples')
        if key not in first:
            continue
        a, b = first[key], second[key]
        if isinstance(a, BaseInstance3DBoxes):
            merged[key] = type(a).cat([a, b])
        else:
            merged[key] = np.concatenate([a, b], axis=0)
    return merged
