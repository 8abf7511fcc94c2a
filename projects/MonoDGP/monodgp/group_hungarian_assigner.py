# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""One-to-many (Group DETR) Hungarian assignment used by MonoDGP.

Modified from mmdet 3.3.0
``mmdet/models/task_modules/assigners/hungarian_assigner.py``.
"""
from typing import Optional

import torch
from mmdet.models.task_modules import AssignResult, HungarianAssigner
from mmdet3d.registry import TASK_UTILS
from mmengine.structures import InstanceData
from scipy.optimize import linear_sum_assignment

__all__ = ['MonoDGPGroupHungarianAssigner']


@TASK_UTILS.register_module()
class MonoDGPGroupHungarianAssigner(HungarianAssigner):
    """Hungarian matching run independently in each group of queries.

    The queries are split into ``num_groups`` consecutive blocks; each
    ground truth is matched to one query per block, so it gets
    ``num_groups`` positives (11 in MonoDGP's training; 1 at inference).
    NaN and inf costs are zeroed as in the official matcher.

    Args:
        match_costs (list[dict]): mmdet match-cost configs.
        num_groups (int): Default number of groups. Defaults to 1.
    """

    def __init__(self, match_costs, num_groups: int = 1) -> None:
        # built from mmdet3d's registry so plugin costs resolve without a
        # default scope; 'mmdet.'-prefixed costs resolve as usual
        self.match_costs = [TASK_UTILS.build(cost) for cost in match_costs]
        self.num_groups = num_groups

    def assign(self,
               pred_instances: InstanceData,
               gt_instances: InstanceData,
               img_meta: Optional[dict] = None,
               num_groups: Optional[int] = None,
               **kwargs) -> AssignResult:
        """Assign each query to a ground truth (1-based) or background (0).

        Args:
            pred_instances (InstanceData): Fields the costs read, each with
                ``num_queries`` rows.
            gt_instances (InstanceData): ``labels`` and the costs' fields.
            img_meta (dict, optional): Passed to the costs.
            num_groups (int, optional): Overrides ``self.num_groups``.

        Returns:
            AssignResult: ``gt_inds`` of shape (num_queries, ).
        """
        num_groups = num_groups or self.num_groups
        num_gts, num_preds = len(gt_instances), len(pred_instances)
        if num_preds % num_groups:
            raise ValueError(f'{num_preds} queries cannot be split into '
                             f'{num_groups} equal groups')
        device = gt_instances.labels.device
        gt_inds = torch.zeros(num_preds, dtype=torch.long, device=device)
        labels = torch.full((num_preds, ), -1, dtype=torch.long,
                            device=device)
        if num_gts == 0 or num_preds == 0:
            return AssignResult(num_gts, gt_inds, None, labels=labels)
        cost = torch.stack([
            match_cost(pred_instances, gt_instances, img_meta=img_meta)
            for match_cost in self.match_costs
        ]).sum(0)
        cost = torch.nan_to_num(
            cost.detach().cpu(), nan=0.0, posinf=0.0, neginf=0.0)
        group_size = num_preds // num_groups
        for start in range(0, num_preds, group_size):
            rows, cols = linear_sum_assignment(cost[start:start + group_size])
            rows = torch.from_numpy(rows).to(device) + start
            cols = torch.from_numpy(cols).to(device)
            gt_inds[rows] = cols + 1
            labels[rows] = gt_instances.labels[cols]
        return AssignResult(num_gts, gt_inds, None, labels=labels)
