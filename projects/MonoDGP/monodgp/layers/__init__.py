# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
from .box_aware_deformable_attention import (
    CPU_SAMPLERS, MonoDGPBoxAwareDeformableAttention, box6d_to_sampling_box,
    use_cpu_sampler)
from .monodgp_layers import (DepthEncoder, DepthEncoderLayer,
                             DepthGuidedDecoder3D, DepthGuidedDecoderLayer3D,
                             VisualDecoder2D, VisualDecoderLayer2D,
                             VisualEncoder, VisualEncoderLayer,
                             group_self_attn_mask, refine_reference,
                             scale_by_valid_ratios)
from .output_only_attention import (AttentionOutputOnly,
                                    MonoDGPMultiheadAttention)
from .sparse_deformable_sampling import multi_scale_deformable_attn_sparse

__all__ = [
    'MonoDGPBoxAwareDeformableAttention', 'box6d_to_sampling_box',
    'CPU_SAMPLERS', 'use_cpu_sampler', 'DepthGuidedDecoder3D',
    'DepthGuidedDecoderLayer3D', 'VisualDecoder2D', 'VisualDecoderLayer2D',
    'VisualEncoder', 'VisualEncoderLayer', 'DepthEncoder',
    'DepthEncoderLayer', 'group_self_attn_mask', 'refine_reference',
    'scale_by_valid_ratios', 'multi_scale_deformable_attn_sparse',
    'AttentionOutputOnly', 'MonoDGPMultiheadAttention'
]
