# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Prediction head, losses and decoding of MonoDGP.

Modified from mmdet 3.3.0 ``models/dense_heads/deformable_detr_head.py``
(method set); behaviour of the official code
(https://github.com/PuFanqi23/MonoDGP, ``lib/models/monodgp/monodgp.py``
``SetCriterion`` and ``lib/helpers/decode_helper.py``). Deltas: each
decoder layer owns exactly one copy of every branch (the official code
builds a fourth, never-used copy of each).
"""
import copy
import math
from typing import Dict, List, Optional, Tuple

import torch
from mmdet.models.layers import MLP
from mmdet.models.utils import multi_apply
from mmdet.utils import reduce_mean
from mmdet3d.registry import MODELS, TASK_UTILS
from mmdet3d.structures import CameraInstance3DBoxes
from mmengine.dist import get_world_size
from mmengine.model import BaseModule
from mmengine.structures import InstanceData
from torch import Tensor, nn

from .layers import refine_reference

__all__ = ['MonoDGPHead', 'original_cam2img', 'decode_queries']

#: Prior probability of the classification bias (DETR-style init).
CLS_PRIOR_PROB = 0.01
#: Initial bias of the first layer's (l, r, t, b) logits (official code).
SIDES_INIT_BIAS = -2.0
#: Test-time decoding of the official code: class-probability threshold
#: (kept: >=) and the top-k of (query, class) pairs.
DEFAULT_TEST_CFG = dict(score_thr=0.2, max_per_img=50)


def original_cam2img(img_meta: dict):
    """The intrinsics of the original image: ``ori_cam2img`` when the
    pipeline resized the image (``cam2img`` is then the resized image's),
    else ``cam2img``."""
    return img_meta.get('ori_cam2img', img_meta['cam2img'])


def decode_queries(coder, test_cfg: dict, cls_scores: Tensor, box6d: Tensor,
                   size_3d: Tensor, depth: Tensor, heading: Tensor,
                   cam2img: Tensor, img_meta: dict) -> Dict[str, Tensor]:
    """Detections of one image's queries: the ``max_per_img`` largest
    (query, class) probabilities, kept where >= ``score_thr``, decoded by
    ``coder`` (``GeometryErrorCoder.decode``).

    Used by :class:`MonoDGPHead` and by the decoding of exported graphs
    (``deployment/decode.py``).

    Args:
        coder (GeometryErrorCoder): The head's coder.
        test_cfg (dict): ``score_thr`` and ``max_per_img``.
        cls_scores (Tensor): Logits, (num_queries, num_classes).
        box6d (Tensor): (num_queries, 6). size_3d (Tensor): (num_queries,
            3). depth (Tensor): (depth, log_sigma), (num_queries, 2).
        heading (Tensor): (num_queries, 2 * bins).
        cam2img (Tensor): Original intrinsics, (3 | 4, 4).
        img_meta (dict): As ``GeometryErrorCoder.decode``.

    Returns:
        dict[str, Tensor]: The coder's ``bboxes_3d``, ``bboxes``, ``alpha``
        plus ``scores`` (``prob * exp(-log_sigma)``) and ``labels``, all
        (num_dets, ...), ordered by class probability, largest first.
    """
    num_classes = cls_scores.size(-1)
    probs = cls_scores.sigmoid().flatten()
    probs, index = probs.topk(min(test_cfg['max_per_img'], len(probs)))
    query, labels = index // num_classes, index % num_classes
    keep = probs >= test_cfg['score_thr']
    probs, query, labels = probs[keep], query[keep], labels[keep]
    decoded = coder.decode(box6d[query], size_3d[query], depth[query, 0],
                           heading[query], cam2img, img_meta)
    return dict(decoded, scores=probs * torch.exp(-depth[query, 1]),
                labels=labels)


def _clones(module: nn.Module, num: int) -> nn.ModuleList:
    """``num`` deep copies with identical initial weights (as official)."""
    return nn.ModuleList([copy.deepcopy(module) for _ in range(num)])


@MODELS.register_module()
class MonoDGPHead(BaseModule):
    """Class, 6-D box, 3D size, heading and depth branches per layer.

    Outputs of the 2D visual decoder layers get the class and box branches
    ("inter" losses: cls, L1 on (l, r, t, b), GIoU, 3D-centre L1); outputs
    of the 3D decoder layers get every branch and every loss; the depth-map
    and region losses are computed once. The class and box branches are
    shared by the two decoders per layer index.

    Args:
        num_classes (int): Classes.
        embed_dims (int): Query channels.
        num_layers (int): Decoder layers (per decoder).
        num_groups (int): Query groups in training (one-to-many).
        bbox_coder (dict): ``GeometryErrorCoder`` config.
        loss_cls, loss_bbox, loss_iou, loss_center, loss_dim, loss_heading,
        loss_depth, loss_depth_map, loss_region (dict, optional): Loss
            configs; ``loss_depth_map`` / ``loss_region`` None skip them.
        train_cfg (dict, optional): Holds the ``assigner``; None builds a
            head for inference only (mmdet3d's ``init_model`` sets it so).
        test_cfg (dict, optional): ``score_thr`` (detections keep a class
            probability >= it) and ``max_per_img``; missing keys take
            :data:`DEFAULT_TEST_CFG`.
        init_cfg (dict, optional): Initialisation config.
    """

    def __init__(self,
                 num_classes: int = 3,
                 embed_dims: int = 256,
                 num_layers: int = 3,
                 num_groups: int = 11,
                 bbox_coder: dict = dict(type='GeometryErrorCoder'),
                 loss_cls: dict = dict(
                     type='mmdet.FocalLoss',
                     use_sigmoid=True,
                     gamma=2.0,
                     alpha=0.25,
                     loss_weight=2.0),
                 loss_bbox: dict = dict(type='mmdet.L1Loss', loss_weight=5.),
                 loss_iou: dict = dict(type='mmdet.GIoULoss', loss_weight=2.),
                 loss_center: dict = dict(
                     type='mmdet.L1Loss', loss_weight=10.),
                 loss_dim: dict = dict(type='MonoDGPDimAwareL1Loss'),
                 loss_heading: dict = dict(type='MonoDGPHeadingBinLoss'),
                 loss_depth: dict = dict(type='MonoDGPLaplacianDepthLoss'),
                 loss_depth_map: Optional[dict] = dict(
                     type='MonoDGPDepthMapFocalLoss'),
                 loss_region: Optional[dict] = dict(type='RegionDiceLoss'),
                 train_cfg: Optional[dict] = dict(
                     assigner=dict(type='MonoDGPGroupHungarianAssigner')),
                 test_cfg: Optional[dict] = None,
                 init_cfg=None) -> None:
        super().__init__(init_cfg=init_cfg)
        self.num_classes = num_classes
        self.num_layers = num_layers
        self.num_groups = num_groups
        self.train_cfg = train_cfg
        self.test_cfg = dict(DEFAULT_TEST_CFG, **(test_cfg or {}))
        self.bbox_coder = TASK_UTILS.build(bbox_coder)
        self.assigner = None
        if train_cfg is not None:
            self.assigner = TASK_UTILS.build(train_cfg['assigner'])
        self.loss_cls = MODELS.build(loss_cls)
        self.loss_bbox = MODELS.build(loss_bbox)
        self.loss_iou = MODELS.build(loss_iou)
        self.loss_center = MODELS.build(loss_center)
        self.loss_dim = MODELS.build(loss_dim)
        self.loss_heading = MODELS.build(loss_heading)
        self.loss_depth = MODELS.build(loss_depth)
        self.loss_depth_map = loss_depth_map and MODELS.build(loss_depth_map)
        self.loss_region = loss_region and MODELS.build(loss_region)
        self._init_layers(embed_dims)

    def _init_layers(self, embed_dims: int) -> None:
        """Branches: one deep copy per decoder layer (official init)."""
        cls_branch = nn.Linear(embed_dims, self.num_classes)
        nn.init.constant_(cls_branch.bias,
                          -math.log((1 - CLS_PRIOR_PROB) / CLS_PRIOR_PROB))
        heading_dims = 2 * self.bbox_coder.num_heading_bins
        self.cls_branches = _clones(cls_branch, self.num_layers)
        self.reg_branches = _clones(
            MLP(embed_dims, embed_dims, 6, 3), self.num_layers)
        self.size_branches = _clones(
            MLP(embed_dims, embed_dims, 3, 2), self.num_layers)
        self.heading_branches = _clones(
            MLP(embed_dims, embed_dims, heading_dims, 2), self.num_layers)
        self.depth_branches = _clones(
            MLP(embed_dims, embed_dims, 2, 2), self.num_layers)
        nn.init.constant_(self.reg_branches[0].layers[-1].bias[2:],
                          SIDES_INIT_BIAS)

    def init_weights(self) -> None:
        """Keep the DETR-style init of ``_init_layers`` (no re-init)."""

    # ----------------------------------------------------------- forward
    def camera_tensors(self, batch_img_metas: List[dict],
                       device: torch.device) -> Tuple[Tensor, Tensor]:
        """Original focal length and original pixels per normalised input
        height (``GeometryErrorCoder.original_height``: from the packed
        ``trans_mat``, or the original image height in the official
        mapping) per image, (bs, ) each."""
        focal = [
            float(original_cam2img(meta)[0][0]) for meta in batch_img_metas
        ]
        height = [
            self.bbox_coder.original_height(meta) for meta in batch_img_metas
        ]
        return (torch.tensor(focal, device=device),
                torch.tensor(height, device=device))

    def forward(self,
                hidden_states: Tensor,
                references: List[Tensor],
                batch_img_metas: List[dict],
                hidden_states_2d: Optional[Tensor] = None,
                references_2d: Optional[List[Tensor]] = None,
                weighted_depth: Optional[Tensor] = None) -> Dict[str, Tensor]:
        """Apply the branches to every decoder layer.

        Args:
            hidden_states (Tensor): 3D decoder outputs, has shape
                (num_decoder_layers, bs, num_queries, dim).
            references (list[Tensor]): 3D decoder input reference of each
                layer, each (bs, num_queries, 2 | 6).
            batch_img_metas (list[dict]): Meta of each image.
            hidden_states_2d (Tensor, optional): 2D decoder outputs, same
                shape as ``hidden_states``.
            references_2d (list[Tensor], optional): 2D decoder input
                references.
            weighted_depth (Tensor, optional): (bs, h_dep, w_dep), for the
                depth modes that read the depth map.

        Returns:
            dict: Per 3D layer, stacked on dim 0: ``cls_scores``
            (num_decoder_layers, bs, num_queries, num_classes), ``box6d``
            (..., 6), ``size_3d`` (..., 3), ``heading`` (..., 24),
            ``depth`` (..., 2) decoded (depth, log_sigma); and for the 2D
            decoder ``cls_scores_2d`` / ``box6d_2d`` (or None).
        """
        focal, img_height = self.camera_tensors(batch_img_metas,
                                                hidden_states.device)
        return self.forward_with_camera(hidden_states, references, focal,
                                        img_height, hidden_states_2d,
                                        references_2d, weighted_depth)

    def forward_with_camera(
            self,
            hidden_states: Tensor,
            references: List[Tensor],
            focal: Tensor,
            img_height: Tensor,
            hidden_states_2d: Optional[Tensor] = None,
            references_2d: Optional[List[Tensor]] = None,
            weighted_depth: Optional[Tensor] = None) -> Dict[str, Tensor]:
        """:meth:`forward` with the camera given as tensors (what an
        exported graph takes as inputs).

        Args:
            focal (Tensor): Original focal length per image, (bs, ).
            img_height (Tensor): Original pixels per normalised input
                height per image (``GeometryErrorCoder.original_height``),
                (bs, ).
            Others: As :meth:`forward`.

        Returns:
            dict: As :meth:`forward`.
        """
        outs = dict(cls_scores=[], box6d=[], size_3d=[], heading=[], depth=[])
        for lvl, query in enumerate(hidden_states):
            box6d = refine_reference(self.reg_branches[lvl](query),
                                     references[lvl])
            size_3d = self.size_branches[lvl](query)
            outs['cls_scores'].append(self.cls_branches[lvl](query))
            outs['box6d'].append(box6d)
            outs['size_3d'].append(size_3d)
            outs['heading'].append(self.heading_branches[lvl](query))
            outs['depth'].append(
                self.bbox_coder.decode_depth(
                    box6d, size_3d, self.depth_branches[lvl](query), focal,
                    img_height, weighted_depth))
        outs = {key: torch.stack(value) for key, value in outs.items()}
        outs['cls_scores_2d'] = outs['box6d_2d'] = None
        if hidden_states_2d is not None:
            outs['cls_scores_2d'] = torch.stack([
                self.cls_branches[lvl](query)
                for lvl, query in enumerate(hidden_states_2d)
            ])
            outs['box6d_2d'] = torch.stack([
                refine_reference(self.reg_branches[lvl](query),
                                 references_2d[lvl])
                for lvl, query in enumerate(hidden_states_2d)
            ])
        return outs

    # ------------------------------------------------------------- loss
    def loss(self, head_inputs: dict, batch_data_samples: list) -> dict:
        """Forward and compute the losses.

        Args:
            head_inputs (dict): Keyword arguments of :meth:`forward` plus
                ``depth_logits`` and ``region_probs`` (or None).
            batch_data_samples (list[Det3DDataSample]): With
                ``gt_instances_3d``, ``gt_instances`` and
                ``gt_region_mask``.

        Returns:
            dict: Losses.
        """
        head_inputs = dict(head_inputs)
        depth_logits = head_inputs.pop('depth_logits')
        region_probs = head_inputs.pop('region_probs')
        batch_img_metas = [s.metainfo for s in batch_data_samples]
        outs = self(batch_img_metas=batch_img_metas, **head_inputs)
        targets = self.get_targets(batch_data_samples)
        return self.loss_by_feat(outs, targets, depth_logits, region_probs,
                                 batch_data_samples)

    def get_targets(self, batch_data_samples: list) -> List[dict]:
        """Encode each image's ground truth.

        Returns:
            list[dict]: Per image ``labels`` (num_gts, ), ``box6d``
            (num_gts, 6), ``bboxes`` (num_gts, 4) normalised xyxy 2D boxes,
            ``size_3d`` (num_gts, 3) as (h, w, l), ``depth`` (num_gts, ),
            ``heading_bin`` and ``heading_res`` (num_gts, ).
        """
        targets = []
        for sample in batch_data_samples:
            gt_3d, gt_2d = sample.gt_instances_3d, sample.gt_instances
            input_h, input_w = sample.metainfo['img_shape'][:2]
            bboxes = gt_2d.bboxes
            bboxes = getattr(bboxes, 'tensor', bboxes).float()
            box6d = self.bbox_coder.encode_box6d(gt_3d.centers_2d.float(),
                                                 bboxes, (input_h, input_w))
            dims = gt_3d.bboxes_3d.dims.to(box6d)  # (l, h, w)
            heading_bin, heading_res = self.bbox_coder.encode_heading(
                gt_3d.alphas.to(box6d))
            targets.append(
                dict(
                    labels=gt_3d.labels_3d.long(),
                    box6d=box6d,
                    bboxes=bboxes / bboxes.new_tensor([input_w, input_h] * 2),
                    size_3d=dims[:, [1, 2, 0]],
                    depth=gt_3d.depths.to(box6d),
                    heading_bin=heading_bin,
                    heading_res=heading_res))
        return targets

    def loss_by_feat(self, outs: dict, targets: List[dict],
                     depth_logits: Optional[Tensor],
                     region_probs: Optional[List[Tensor]],
                     batch_data_samples: list) -> Dict[str, Tensor]:
        """Losses of every layer of both decoders, depth map and region.

        The normaliser is ``num_gts * num_groups`` (training) summed over
        the batch and averaged over processes, at least 1. Every layer is
        matched first, with one copy of all cost matrices to the host.
        """
        num_groups = self.num_groups if self.training else 1
        num_gts = sum(len(t['labels']) for t in targets) * num_groups
        avg_factor = self.loss_normaliser(num_gts, outs['box6d'])
        keys_3d = ('cls_scores', 'box6d', 'size_3d', 'heading', 'depth')
        num_3d = len(outs['box6d'])
        layers = [(('' if lvl == num_3d - 1 else f'd{lvl}.'),
                   {key: outs[key][lvl] for key in keys_3d})
                  for lvl in range(num_3d)]
        if outs['cls_scores_2d'] is not None:
            layers += [(f'd2d{lvl}.', dict(cls_scores=outs['cls_scores_2d'][
                lvl], box6d=outs['box6d_2d'][lvl]))
                       for lvl in range(len(outs['box6d_2d']))]
        matches = self.assign([layer for _, layer in layers], targets,
                              num_groups)
        losses = {}
        for (prefix, layer), match in zip(layers, matches):
            losses.update({
                prefix + k: v
                for k, v in self.loss_by_feat_single(
                    layer, targets, match, avg_factor).items()
            })
        if self.loss_depth_map is not None:
            losses['loss_depth_map'] = self.loss_depth_map(
                depth_logits, [t['bboxes'] for t in targets],
                [t['depth'] for t in targets])
        if self.loss_region is not None and region_probs is not None:
            gt_mask = torch.stack([
                s.gt_region_mask.to(region_probs[0].device)
                for s in batch_data_samples
            ])
            losses['loss_region'] = self.loss_region(region_probs, gt_mask)
        return losses

    @staticmethod
    def loss_normaliser(num_gts: int, like: Tensor) -> float:
        """``num_gts`` averaged over the processes, at least 1 (a Python
        number, as the official code's; the average needs a collective,
        and so a wait for the device, only in a distributed run)."""
        if get_world_size() > 1:
            num_gts = reduce_mean(like.new_tensor(num_gts)).item()
        return max(float(num_gts), 1.)

    def assign(self, layers: List[dict], targets: List[dict],
               num_groups: int) -> List[Tuple[Tensor, Tensor, Tensor]]:
        """Match every layer's queries to the ground truth, per image, with
        one :meth:`MonoDGPGroupHungarianAssigner.match` call.

        Args:
            layers (list[dict]): ``cls_scores`` (bs, num_queries,
                num_classes) and ``box6d`` (bs, num_queries, 6) of each
                decoder layer.
            targets (list[dict]): From :meth:`get_targets`.
            num_groups (int): Query groups.

        Returns:
            list[tuple[Tensor]]: Per layer, the batch index, query index
            and (batch-wide) target index of every positive, each
            (num_pos, ), in batch then query order.
        """
        if self.assigner is None:
            raise RuntimeError(
                'MonoDGPHead was built without train_cfg (for inference, as '
                "mmdet3d's init_model does): it cannot compute losses")
        gts = [
            InstanceData(
                labels=target['labels'],
                bboxes=self.bbox_coder.box6d_to_xyxy(target['box6d']),
                centers=target['box6d'][:, :2],
                sides=target['box6d'][:, 2:]) for target in targets
        ]
        pairs = []
        for layer in layers:
            for i, gt in enumerate(gts):
                box6d = layer['box6d'][i].detach()
                pairs.append((InstanceData(
                    scores=layer['cls_scores'][i].detach(),
                    bboxes=self.bbox_coder.box6d_to_xyxy(box6d),
                    centers=box6d[:, :2],
                    sides=box6d[:, 2:]), gt))
        matched = self.assigner.match(pairs, num_groups)
        offsets = [0]
        for target in targets[:-1]:
            offsets.append(offsets[-1] + len(target['labels']))
        out = []
        for start in range(0, len(matched), len(targets)):
            per_image = matched[start:start + len(targets)]
            out.append((torch.cat([
                torch.full_like(query, i)
                for i, (query, _) in enumerate(per_image)
            ]), torch.cat([query for query, _ in per_image]), torch.cat([
                gt + offset for (_, gt), offset in zip(per_image, offsets)
            ])))
        return out

    def loss_by_feat_single(self, layer: dict, targets: List[dict],
                            match: Tuple[Tensor, Tensor, Tensor],
                            avg_factor: float) -> Dict[str, Tensor]:
        """Losses of one decoder layer.

        Args:
            layer (dict): ``cls_scores`` (bs, num_queries, num_classes),
                ``box6d`` (bs, num_queries, 6) and, for 3D layers,
                ``size_3d``, ``heading``, ``depth``.
            targets (list[dict]): From :meth:`get_targets`.
            match (tuple[Tensor]): The layer's batch, query and target
                indices of :meth:`assign`.
            avg_factor (float): Normaliser.

        Returns:
            dict: ``loss_cls``, ``loss_bbox``, ``loss_iou``,
            ``loss_center`` and, for 3D layers, ``loss_dim``,
            ``loss_heading``, ``loss_depth``.
        """
        batch_idx, query_idx, target_idx = match
        gt = {
            key: torch.cat([t[key] for t in targets])[target_idx]
            for key in targets[0]
        }
        cls_scores = layer['cls_scores']
        labels = torch.full(cls_scores.shape[:2], self.num_classes,
                            dtype=torch.long, device=cls_scores.device)
        labels[batch_idx, query_idx] = gt['labels']
        losses = dict(
            loss_cls=self.loss_cls(
                cls_scores.flatten(0, 1), labels.flatten(),
                avg_factor=avg_factor))
        losses.update(
            self.loss_box6d(layer['box6d'][batch_idx, query_idx],
                            gt['box6d'], avg_factor))
        if 'depth' in layer:
            pos = (batch_idx, query_idx)
            losses['loss_dim'] = self.loss_dim(
                layer['size_3d'][pos], gt['size_3d'], avg_factor=avg_factor)
            losses['loss_heading'] = self.loss_heading(
                layer['heading'][pos], gt['heading_bin'], gt['heading_res'],
                avg_factor=avg_factor)
            losses['loss_depth'] = self.loss_depth(
                layer['depth'][pos], gt['depth'], avg_factor=avg_factor)
        return losses

    def loss_box6d(self, pred: Tensor, target: Tensor,
                   avg_factor: float) -> Dict[str, Tensor]:
        """L1 on (l, r, t, b), GIoU of the 2D box, L1 on the 3D centre.

        Args:
            pred (Tensor): Matched predictions, (num_pos, 6).
            target (Tensor): Their targets, (num_pos, 6).
            avg_factor (float): Normaliser.
        """
        if len(pred) == 0:
            zero = pred.sum() * 0
            return dict(loss_bbox=zero, loss_iou=zero, loss_center=zero)
        coder = self.bbox_coder
        return dict(
            loss_bbox=self.loss_bbox(
                pred[:, 2:], target[:, 2:], avg_factor=avg_factor),
            loss_iou=self.loss_iou(
                coder.box6d_to_xyxy(torch.nan_to_num(pred)),
                coder.box6d_to_xyxy(target),
                avg_factor=avg_factor),
            loss_center=self.loss_center(
                pred[:, :2], target[:, :2], avg_factor=avg_factor))

    # ---------------------------------------------------------- predict
    def predict(self, head_inputs: dict, batch_data_samples: list,
                rescale: bool = True) -> Tuple[list, list]:
        """Forward and decode the last layer.

        Returns:
            tuple[list[InstanceData]]: 3D results (``bboxes_3d``,
            ``scores_3d``, ``labels_3d``, ``alphas``) and 2D results
            (``bboxes``, ``scores``, ``labels``) per image.
        """
        head_inputs = dict(head_inputs)
        head_inputs.pop('depth_logits', None)
        head_inputs.pop('region_probs', None)
        batch_img_metas = [s.metainfo for s in batch_data_samples]
        outs = self(batch_img_metas=batch_img_metas, **head_inputs)
        return self.predict_by_feat(outs, batch_img_metas)

    def predict_by_feat(self, outs: dict,
                        batch_img_metas: List[dict]) -> Tuple[list, list]:
        """Decode the last 3D decoder layer of every image."""
        results = multi_apply(self._predict_single, outs['cls_scores'][-1],
                              outs['box6d'][-1], outs['size_3d'][-1],
                              outs['depth'][-1], outs['heading'][-1],
                              batch_img_metas)
        return results[0], results[1]

    def _predict_single(self, cls_scores: Tensor, box6d: Tensor,
                        size_3d: Tensor, depth: Tensor, heading: Tensor,
                        img_meta: dict) -> Tuple[InstanceData, InstanceData]:
        """Top-k (query, class) pairs, class-prob threshold, then decode.

        The score is ``prob * exp(-log_sigma)`` (it can exceed 1; only the
        ranking matters), as the official code. ``alphas`` (num_dets, ) is
        the predicted observation angle, which the official result files
        carry (``MonoDGPKittiMetric(protocol='official')`` writes it);
        the 2D results are the same detections, in the same order.
        """
        cam2img = box6d.new_tensor(original_cam2img(img_meta))
        decoded = decode_queries(self.bbox_coder, self.test_cfg, cls_scores,
                                 box6d, size_3d, depth, heading, cam2img,
                                 img_meta)
        scores, labels = decoded['scores'], decoded['labels']
        box_type = img_meta.get('box_type_3d', CameraInstance3DBoxes)
        results_3d = InstanceData(
            bboxes_3d=box_type(
                decoded['bboxes_3d'],
                box_dim=self.bbox_coder.code_size,
                origin=(0.5, 1.0, 0.5)),
            scores_3d=scores,
            labels_3d=labels,
            alphas=decoded['alpha'])
        results_2d = InstanceData(
            bboxes=decoded['bboxes'], scores=scores, labels=labels)
        return results_3d, results_2d
