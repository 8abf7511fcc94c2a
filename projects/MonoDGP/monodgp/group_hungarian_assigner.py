# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""One-to-many (Group DETR) Hungarian assignment used by MonoDGP.

Modified from mmdet 3.3.0
``mmdet/models/task_modules/assigners/hungarian_assigner.py``.
"""
from typing import List, Optional, Sequence, Tuple

import numpy as np
import torch
from mmdet.models.task_modules import AssignResult, HungarianAssigner
from mmdet3d.registry import TASK_UTILS
from mmengine.structures import InstanceData
from scipy.optimize import linear_sum_assignment
from torch import Tensor

__all__ = ['MonoDGPGroupHungarianAssigner']


@TASK_UTILS.register_module()
class MonoDGPGroupHungarianAssigner(HungarianAssigner):
    """Hungarian matching run independently in each group of queries.

    The queries are split into ``num_groups`` consecutive blocks; each
    ground truth is matched to one query per block, so it gets
    ``num_groups`` positives (11 in MonoDGP's training; 1 at inference).
    NaN and inf costs are zeroed as in the official matcher.

    :meth:`match` solves many (prediction, ground truth) pairs at once, the
    decoder layers and images of a training step, with one copy of all
    their cost matrices to the host (scipy solves there) and one copy of
    all the matches back, instead of a few per pair and group.

    Args:
        match_costs (list[dict]): mmdet match-cost configs.
        num_groups (int): Default number of groups. Defaults to 1.
    """

    def __init__(self, match_costs, num_groups: int = 1) -> None:
        # built from mmdet3d's registry so plugin costs resolve without a
        # default scope; 'mmdet.'-prefixed costs resolve as usual
        self.match_costs = [TASK_UTILS.build(cost) for cost in match_costs]
        self.num_groups = num_groups

    def cost(self, pred_instances: InstanceData, gt_instances: InstanceData,
             img_meta: Optional[dict] = None) -> Tensor:
        """The summed match costs, (num_queries, num_gts)."""
        return torch.stack([
            match_cost(pred_instances, gt_instances, img_meta=img_meta)
            for match_cost in self.match_costs
        ]).sum(0)

    def match(self,
              pairs: Sequence[Tuple[InstanceData, InstanceData]],
              num_groups: Optional[int] = None
              ) -> List[Tuple[Tensor, Tensor]]:
        """The matched queries of several (predictions, ground truth)
        pairs.

        Args:
            pairs (Sequence[tuple]): (pred_instances, gt_instances) or
                (pred_instances, gt_instances, img_meta); the predictions
                have the fields the costs read, the ground truths
                ``labels`` too.
            num_groups (int, optional): Overrides ``self.num_groups``.

        Returns:
            list[tuple[Tensor]]: Per pair, the matched query indices and
            the index of each one's ground truth, (num_matched, ) long on
            the ground truths' device, ordered by query.
        """
        num_groups = num_groups or self.num_groups
        for pred, *_ in pairs:
            if len(pred) % num_groups:
                raise ValueError(f'{len(pred)} queries cannot be split into '
                                 f'{num_groups} equal groups')
        solved = [i for i, (pred, gt, *_) in enumerate(pairs)
                  if len(pred) and len(gt)]
        costs = [self.cost(*pairs[i]).detach() for i in solved]
        host = torch.cat([c.flatten() for c in costs]).cpu().numpy() \
            if costs else np.zeros(0, np.float32)
        host = np.nan_to_num(host, nan=0.0, posinf=0.0, neginf=0.0)
        rows, cols, counts = [], [], [0] * len(pairs)
        offset = 0
        for i, cost in zip(solved, costs):
            num_preds, num_gts = cost.shape
            matrix = host[offset:offset + num_preds * num_gts].reshape(
                num_preds, num_gts)
            offset += num_preds * num_gts
            group_size = num_preds // num_groups
            for start in range(0, num_preds, group_size):
                row, col = linear_sum_assignment(
                    matrix[start:start + group_size])
                rows.append(row + start)
                cols.append(col)
                counts[i] += len(row)
        device = pairs[0][1].labels.device if pairs else torch.device('cpu')
        both = np.stack([np.concatenate(rows), np.concatenate(cols)]) \
            if rows else np.zeros((2, 0), np.int64)
        both = torch.from_numpy(both.astype(np.int64)).to(device)
        return list(zip(both[0].split(counts), both[1].split(counts)))

    def assign(self,
               pred_instances: InstanceData,
               gt_instances: InstanceData,
               img_meta: Optional[dict] = None,
               num_groups: Optional[int] = None,
               **kwargs) -> AssignResult:
        """Assign each query to a ground truth (1-based) or background (0),
        mmdet's interface (one pair; :meth:`match` solves many).

        Args:
            pred_instances (InstanceData): Fields the costs read, each with
                ``num_queries`` rows.
            gt_instances (InstanceData): ``labels`` and the costs' fields.
            img_meta (dict, optional): Passed to the costs.
            num_groups (int, optional): Overrides ``self.num_groups``.

        Returns:
            AssignResult: ``gt_inds`` of shape (num_queries, ).
        """
        num_gts, num_preds = len(gt_instances), len(pred_instances)
        device = gt_instances.labels.device
        gt_inds = torch.zeros(num_preds, dtype=torch.long, device=device)
        labels = torch.full((num_preds, ), -1, dtype=torch.long,
                            device=device)
        (rows, cols), = self.match(
            [(pred_instances, gt_instances, img_meta)], num_groups)
        gt_inds[rows] = cols + 1
        labels[rows] = gt_instances.labels[cols]
        return AssignResult(num_gts, gt_inds, None, labels=labels)
