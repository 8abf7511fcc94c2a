# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""MonoDGP detector.

MonoDGP: Monocular 3D Object Detection with Decoupled-Query and
Geometry-Error Priors (CVPR 2025, https://arxiv.org/abs/2410.19590);
official code https://github.com/PuFanqi23/MonoDGP. The stage methods
follow mmdet 3.3.0's ``DetectionTransformer`` / ``DeformableDETR`` names
(``pre_transformer``, ``forward_encoder``, ``pre_decoder``,
``forward_decoder``); the class derives from mmdet3d's ``Base3DDetector``
instead, because that template runs one encoder and one decoder and MonoDGP
adds a depth branch and a second (3D) decoder fed by the first.

Stages::

    backbone -> input projection (neck) -> RegionSegmentationHead
      -> { visual encoder  ||  depth predictor + depth encoder }
      -> 2D visual decoder -> query init (last hidden state, detached
         reference) -> 3D depth-guided decoder -> MonoDGPHead

Deltas from the official code: dead parameters are not built (RSH
deconvs, the fourth copy of every head branch, the unused depth positional
embedding); padding masks are derived from ``img_shape`` (the official
code never pads); the padded 6-D reference is scaled per axis.
"""
from collections import OrderedDict
from typing import Dict, List, Optional, Tuple

import torch
import torch.nn.functional as F
from mmdet.models.detectors import DeformableDETR
from mmdet.models.layers import SinePositionalEncoding
from mmdet3d.models.detectors import Base3DDetector
from mmdet3d.registry import MODELS
from mmdet3d.structures import Det3DDataSample
from torch import Tensor, nn
from torch.nn.init import normal_

from .layers import (DepthGuidedDecoder3D, VisualDecoder2D, VisualEncoder,
                     group_self_attn_mask)
from .monodgp_head import original_cam2img
from .precision import FP32, autocast, check_precision, float32, to_float32

__all__ = ['MonoDGP']

#: Input size used to probe the backbone's output channels.
PROBE_SIZE = 64


@MODELS.register_module()
class MonoDGP(Base3DDetector):
    """MonoDGP monocular 3D detector.

    Args:
        backbone (dict): Any mmdet backbone (``out_indices`` give the
            levels fed to the input projection).
        neck (dict): Input projection, ``mmdet.ChannelMapper``; its
            ``in_channels`` are inferred from the backbone.
        region_seg_head (dict, optional): ``RegionSegmentationHead``; None
            disables region enhancement ("w/o region segment").
        depth_predictor (dict): ``MonoDGPDepthPredictor``.
        encoder (dict): ``VisualEncoder`` (mmdet's
            ``DeformableDetrTransformerEncoder`` arguments).
        decoder (dict, optional): ``VisualDecoder2D`` (2D visual decoder);
            None disables the decoupled query (MonoDETR-style: the 3D
            decoder starts from the learned queries).
        decoder_3d (dict): ``DepthGuidedDecoder3D``.
        positional_encoding (dict): mmdet ``SinePositionalEncoding``.
        bbox_head (dict): ``MonoDGPHead``.
        num_queries (int): Queries per group (used at inference).
        num_groups (int): Query groups in training.
        num_feature_levels (int): Levels after the input projection.
        group_attn_isolated (bool): Mask self-attention between groups in
            training. The official code does not (False).
        inference_precision (str): ``'fp32'`` (default, as the official
            code) or ``'bf16'``: bfloat16 autocast of the network at
            inference with float32 where precision matters (see
            ``precision.py``).
        train_cfg, test_cfg, data_preprocessor, init_cfg: As mmdet.
    """

    def __init__(self,
                 backbone: dict,
                 neck: dict,
                 depth_predictor: dict,
                 encoder: dict,
                 decoder_3d: dict,
                 bbox_head: dict,
                 positional_encoding: dict,
                 region_seg_head: Optional[dict] = None,
                 decoder: Optional[dict] = None,
                 num_queries: int = 50,
                 num_groups: int = 11,
                 num_feature_levels: int = 4,
                 group_attn_isolated: bool = False,
                 inference_precision: str = FP32,
                 train_cfg: Optional[dict] = None,
                 test_cfg: Optional[dict] = None,
                 data_preprocessor: Optional[dict] = None,
                 init_cfg=None) -> None:
        super().__init__(
            data_preprocessor=data_preprocessor, init_cfg=init_cfg)
        for key in ('train_cfg', 'test_cfg', 'num_groups'):
            assert key not in bbox_head, \
                f'bbox_head.{key} is set by the detector'
        if 'in_channels' in neck:
            raise ValueError('neck.in_channels is inferred from the backbone')
        self.train_cfg, self.test_cfg = train_cfg, test_cfg
        self.num_queries = num_queries
        self.num_groups = num_groups
        self.num_feature_levels = num_feature_levels
        self.group_attn_isolated = group_attn_isolated
        self.inference_precision = check_precision(inference_precision)
        self.backbone = MODELS.build(backbone)
        self.neck = MODELS.build(
            dict(neck, in_channels=self.backbone_channels()))
        self.region_seg_head = region_seg_head and MODELS.build(
            region_seg_head)
        self.depth_predictor = MODELS.build(depth_predictor)
        self.bbox_head = MODELS.build(
            dict(
                bbox_head,
                num_groups=num_groups,
                train_cfg=train_cfg,
                test_cfg=test_cfg))
        self.positional_encoding = SinePositionalEncoding(
            **positional_encoding)
        self.encoder = VisualEncoder(**encoder)
        self.decoder = decoder and VisualDecoder2D(**decoder)
        self.decoder_3d = DepthGuidedDecoder3D(**decoder_3d)
        self._init_layers()

    def backbone_channels(self) -> List[int]:
        """Output channels of every backbone level, found by a probe."""
        was_training = self.backbone.training
        self.backbone.eval()
        with torch.no_grad():
            feats = self.backbone(torch.zeros(1, 3, PROBE_SIZE, PROBE_SIZE))
        self.backbone.train(was_training)
        return [feat.shape[1] for feat in feats]

    def _init_layers(self) -> None:
        """Queries (query_pos and content halves), level embeddings and the
        initial reference projection."""
        embed_dims = self.encoder.embed_dims
        self.embed_dims = embed_dims
        self.query_embedding = nn.Embedding(
            self.num_queries * self.num_groups, embed_dims * 2)
        # zeros until init_weights draws them: a model built without
        # init_weights (mmdet3d's init_model) never holds uninitialised memory
        self.level_embed = nn.Parameter(
            torch.zeros(self.num_feature_levels, embed_dims))
        self.reference_points_fc = nn.Linear(embed_dims, 2)

    def init_weights(self) -> None:
        """Initialize weights as the official code (Deformable DETR)."""
        super().init_weights()
        for module in (self.encoder, self.decoder, self.decoder_3d):
            if module is None:
                continue
            for p in module.parameters():
                if p.dim() > 1:
                    nn.init.xavier_uniform_(p)
            for m in module.modules():
                if hasattr(m, 'sampling_offsets'):
                    m.init_weights()
        nn.init.xavier_uniform_(self.reference_points_fc.weight, gain=1.0)
        nn.init.constant_(self.reference_points_fc.bias, 0.)
        normal_(self.level_embed)

    # --------------------------------------------------------- features
    def extract_feat(self, batch_inputs: Tensor) -> Tuple[Tensor]:
        """Backbone then input projection.

        Args:
            batch_inputs (Tensor): Has shape (bs, 3, h, w).

        Returns:
            tuple[Tensor]: ``num_feature_levels`` maps (bs, dim, h_lvl,
            w_lvl).
        """
        return self.neck(self.backbone(batch_inputs))

    def forward_features(self, batch_inputs: Tensor,
                         batch_data_samples: list) -> Dict:
        """:meth:`extract_feat` then :meth:`forward_transformer`; at
        inference in the inference precision.

        At inference the input is channels-last (oneDNN's convolutions run
        faster on it; same values). With ``inference_precision='bf16'`` the
        stages run under bfloat16 autocast (the float32 parts are listed in
        ``precision.py``); the returned tensors are float32 either way.

        Args:
            batch_inputs (Tensor): Has shape (bs, 3, h, w).
            batch_data_samples (list[Det3DDataSample]): Their metainfo.

        Returns:
            dict: What :meth:`forward_transformer` returns.
        """
        precision = FP32 if self.training else self.inference_precision
        if not self.training:
            batch_inputs = batch_inputs.contiguous(
                memory_format=torch.channels_last)
        with autocast(precision, batch_inputs.device.type):  # fp32: none
            head_inputs = self.forward_transformer(
                self.extract_feat(batch_inputs), batch_data_samples)
        return to_float32(head_inputs)

    def forward_transformer(self, img_feats: Tuple[Tensor],
                            batch_data_samples: list) -> Dict:
        """Region head, encoders and both decoders.

        Returns:
            dict: Keyword inputs of the head (``hidden_states``,
            ``references``, ``hidden_states_2d``, ``references_2d``,
            ``weighted_depth``, ``depth_logits``, ``region_probs``).
        """
        region = self.forward_region_head(img_feats)
        encoder_inputs, decoder_inputs = self.pre_transformer(
            region['mlvl_feats'], batch_data_samples)
        memory = self.forward_encoder(**encoder_inputs)['memory']
        depth = self.forward_depth(region, decoder_inputs)
        query_inputs = self.pre_decoder(memory, len(batch_data_samples))
        # both decoders in float32 under bf16 autocast (50 queries: cheap;
        # they set the boxes and the depth the head decodes)
        out_2d = float32(
            self.forward_decoder, memory=memory, **query_inputs,
            **decoder_inputs)
        out_3d = float32(
            self.forward_decoder_3d, memory=memory, out_2d=out_2d,
            query_inputs=query_inputs, depth=depth, **decoder_inputs)
        return dict(
            **out_3d,
            hidden_states_2d=out_2d.get('hidden_states'),
            references_2d=out_2d.get('references'),
            weighted_depth=depth['weighted_depth'],
            depth_logits=depth['depth_logits'],
            region_probs=region['region_probs'])

    def forward_region_head(self, mlvl_feats: Tuple[Tensor]) -> Dict:
        """RSH enhancement; identity (no probabilities) without RSH."""
        if self.region_seg_head is None:
            return dict(
                mlvl_feats=list(mlvl_feats), region_probs=None,
                seg_masks=None)
        return self.region_seg_head(list(mlvl_feats))

    def pre_transformer(self, mlvl_feats: List[Tensor],
                        batch_data_samples: list) -> Tuple[Dict, Dict]:
        """Padding masks, positional encodings and flattened levels.

        The masks come from ``img_shape`` versus ``batch_input_shape``
        (mmdet3d's preprocessor builds none).

        Returns:
            tuple[dict]: Encoder inputs (``feat``, ``feat_mask``,
            ``feat_pos``, ``spatial_shapes``, ``level_start_index``,
            ``valid_ratios``) and decoder inputs (``memory_mask``,
            ``spatial_shapes``, ``level_start_index``, ``valid_ratios``,
            plus ``mlvl_masks`` / ``mlvl_pos`` for the depth predictor).
        """
        bs = mlvl_feats[0].size(0)
        input_h, input_w = batch_data_samples[0].batch_input_shape
        masks = mlvl_feats[0].new_ones((bs, input_h, input_w),
                                       dtype=torch.float32)
        for i, sample in enumerate(batch_data_samples):
            img_h, img_w = sample.img_shape[:2]
            masks[i, :img_h, :img_w] = 0
        mlvl_masks, mlvl_pos, flat_feats, flat_masks, flat_pos = \
            [], [], [], [], []
        spatial_shapes = []
        for lvl, feat in enumerate(mlvl_feats):
            mask = F.interpolate(
                masks[None], size=feat.shape[-2:]).to(torch.bool)[0]
            pos = self.positional_encoding(mask)
            mlvl_masks.append(mask)
            mlvl_pos.append(pos)
            spatial_shapes.append(feat.shape[-2:])
            # (bs, dim, h, w) -> (bs, h * w, dim)
            flat_feats.append(feat.flatten(2).transpose(1, 2))
            flat_pos.append(
                pos.flatten(2).transpose(1, 2) + self.level_embed[lvl])
            flat_masks.append(mask.flatten(1))
        spatial_shapes = torch.as_tensor(
            spatial_shapes, dtype=torch.long, device=masks.device)
        level_start_index = torch.cat((spatial_shapes.new_zeros(
            (1, )), spatial_shapes.prod(1).cumsum(0)[:-1]))
        valid_ratios = torch.stack(
            [DeformableDETR.get_valid_ratio(m) for m in mlvl_masks], 1)
        shared = dict(
            spatial_shapes=spatial_shapes,
            level_start_index=level_start_index,
            valid_ratios=valid_ratios)
        encoder_inputs = dict(
            feat=torch.cat(flat_feats, 1),
            feat_mask=torch.cat(flat_masks, 1),
            feat_pos=torch.cat(flat_pos, 1),
            **shared)
        decoder_inputs = dict(
            memory_mask=encoder_inputs['feat_mask'],
            mlvl_masks=mlvl_masks,
            mlvl_pos=mlvl_pos,
            **shared)
        return encoder_inputs, decoder_inputs

    def forward_encoder(self, feat: Tensor, feat_mask: Tensor,
                        feat_pos: Tensor, spatial_shapes: Tensor,
                        level_start_index: Tensor,
                        valid_ratios: Tensor) -> Dict:
        """Visual encoder; returns ``memory`` (bs, num_feat_points, dim)."""
        memory = self.encoder(
            query=feat,
            query_pos=feat_pos,
            key_padding_mask=feat_mask,
            spatial_shapes=spatial_shapes,
            level_start_index=level_start_index,
            valid_ratios=valid_ratios)
        return dict(memory=memory)

    def forward_depth(self, region: Dict, decoder_inputs: Dict) -> Dict:
        """Depth predictor on the stride-16 level (see
        MonoDGPDepthPredictor)."""
        seg_masks = region['seg_masks']
        return self.depth_predictor(
            region['mlvl_feats'], decoder_inputs['mlvl_masks'][1],
            decoder_inputs['mlvl_pos'][1],
            None if seg_masks is None else seg_masks[1])

    def pre_decoder(self, memory: Tensor, bs: int) -> Dict:
        """Split the learned queries; group 0 only at inference.

        Returns:
            dict: ``query``, ``query_pos`` (bs, num_queries_all, dim) and
            ``reference_points`` (bs, num_queries_all, 2).
        """
        weight = self.query_embedding.weight
        if not self.training:
            weight = weight[:self.num_queries]
        query_pos, query = weight.split(self.embed_dims, dim=1)
        query_pos = query_pos.unsqueeze(0).expand(bs, -1, -1)
        query = query.unsqueeze(0).expand(bs, -1, -1)
        reference_points = float32(self.reference_points_fc,
                                   query_pos).sigmoid()
        return dict(
            query=query, query_pos=query_pos,
            reference_points=reference_points)

    def self_attn_mask(self, num_queries: int,
                       device: torch.device) -> Optional[Tensor]:
        """Group isolation mask in training, if switched on."""
        if not (self.training and self.group_attn_isolated):
            return None
        return group_self_attn_mask(num_queries, self.num_queries, device)

    def forward_decoder(self, query: Tensor, query_pos: Tensor,
                        reference_points: Tensor, memory: Tensor,
                        memory_mask: Tensor, spatial_shapes: Tensor,
                        level_start_index: Tensor, valid_ratios: Tensor,
                        **kwargs) -> Dict:
        """2D visual decoder (empty dict when decoupling is off)."""
        if self.decoder is None:
            return dict()
        hidden_states, references = self.decoder(
            query=query,
            query_pos=query_pos,
            value=memory,
            key_padding_mask=memory_mask,
            reference_points=reference_points,
            spatial_shapes=spatial_shapes,
            level_start_index=level_start_index,
            valid_ratios=valid_ratios,
            self_attn_mask=self.self_attn_mask(query.size(1), query.device),
            reg_branches=self.bbox_head.reg_branches)
        return dict(hidden_states=hidden_states, references=references)

    def forward_decoder_3d(self, memory: Tensor, out_2d: Dict,
                           query_inputs: Dict, depth: Dict,
                           memory_mask: Tensor, spatial_shapes: Tensor,
                           level_start_index: Tensor, valid_ratios: Tensor,
                           **kwargs) -> Dict:
        """3D depth-guided decoder.

        NOTE: with the decoupled query, the 3D queries are the 2D decoder's
        last hidden state (not detached) and its last refined reference
        (detached), with no positional query; otherwise the learned queries
        and their positional part, as MonoDETR.

        Returns:
            dict: ``hidden_states`` (num_decoder_layers, bs, num_queries,
            dim) and ``references`` (list of each layer's input reference).
        """
        if out_2d:
            query = out_2d['hidden_states'][-1]
            reference = out_2d['references'][-1]
            query_pos = None
        else:
            query = query_inputs['query']
            reference = query_inputs['reference_points']
            query_pos = query_inputs['query_pos']
        hidden_states, references = self.decoder_3d(
            query=query,
            query_pos=query_pos,
            value=memory,
            depth_memory=depth['depth_memory'],
            depth_padding_mask=depth['depth_padding_mask'],
            key_padding_mask=memory_mask,
            reference_points=reference,
            spatial_shapes=spatial_shapes,
            level_start_index=level_start_index,
            valid_ratios=valid_ratios,
            self_attn_mask=self.self_attn_mask(query.size(1), query.device),
            reg_branches=self.bbox_head.reg_branches)
        return dict(hidden_states=hidden_states, references=references[:-1])

    # --------------------------------------------------------- interface
    def parse_losses(self, losses: Dict[str, Tensor]
                     ) -> Tuple[Tensor, Dict[str, float]]:
        """mmengine's ``parse_losses`` with the logged values as Python
        numbers, copied to the host together (mmengine's
        ``RuntimeInfoHook`` would copy each of the 36 on its own)."""
        loss, log_vars = super().parse_losses(losses)
        values = torch.stack([
            value.detach().float().reshape(()) for value in log_vars.values()
        ]).tolist()
        return loss, OrderedDict(zip(log_vars, values))

    def loss(self, batch_inputs: dict, batch_data_samples: list) -> dict:
        """Losses of a batch (mmdet3d inputs: ``batch_inputs['imgs']``)."""
        head_inputs = self.forward_features(batch_inputs['imgs'],
                                            batch_data_samples)
        # the head, the matching and the losses in float32 under any
        # autocast (precision.py)
        return float32(self.bbox_head.loss, head_inputs, batch_data_samples)

    def predict(self,
                batch_inputs: dict,
                batch_data_samples: list,
                rescale: bool = True) -> List[Det3DDataSample]:
        """Predict ``pred_instances_3d`` (CameraInstance3DBoxes,
        ``scores_3d``, ``labels_3d``, the predicted ``alphas``) and 2D
        ``pred_instances``.

        NOTE: the predictions are in the original camera frame and pixels,
        so the returned samples carry the original image's ``cam2img``
        (mmdet3d's visualisers draw them on the original image with it).
        """
        head_inputs = self.forward_features(batch_inputs['imgs'],
                                            batch_data_samples)
        results_3d, results_2d = float32(self.bbox_head.predict,
                                         head_inputs, batch_data_samples)
        batch_data_samples = self.add_pred_to_datasample(
            batch_data_samples, results_3d, results_2d)
        for sample in batch_data_samples:
            sample.set_metainfo(
                dict(cam2img=original_cam2img(sample.metainfo)))
        return batch_data_samples

    def _forward(self, batch_inputs: dict,
                 batch_data_samples: Optional[list] = None) -> dict:
        """Raw head outputs (no post-processing)."""
        head_inputs = self.forward_features(batch_inputs['imgs'],
                                            batch_data_samples)
        head_inputs.pop('depth_logits')
        head_inputs.pop('region_probs')
        batch_img_metas = [s.metainfo for s in batch_data_samples]
        return float32(self.bbox_head, batch_img_metas=batch_img_metas,
                       **head_inputs)
