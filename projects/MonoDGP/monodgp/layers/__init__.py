# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
from .box_aware_deformable_attention import (
    CPU_SAMPLERS, MonoDGPBoxAwareDeformableAttention, box6d_to_sampling_box,
    use_cpu_sampler)
from .cpu_dropout import (CPU_DROPOUTS, PCG64Dropout, keep_mask,
                          use_cpu_dropout)
from .atlas_deformable_sampling import multi_scale_deformable_attn_atlas
from .sparse_deformable_sampling import multi_scale_deformable_attn_sparse
from .monodgp_layers import (AttentionOutputOnly, DepthGuidedDecoder3D,
                             DepthGuidedDecoderLayer3D,
                             VisualDecoder2D, VisualDecoderLayer2D,
                             VisualEncoder, VisualEncoderLayer,
                             attention_outputs_only, group_self_attn_mask,
                             refine_reference, scale_by_valid_ratios)

__all__ = [
    'MonoDGPBoxAwareDeformableAttention', 'box6d_to_sampling_box',
    'CPU_SAMPLERS', 'use_cpu_sampler', 'DepthGuidedDecoder3D',
    'DepthGuidedDecoderLayer3D', 'VisualDecoder2D', 'VisualDecoderLayer2D',
    'VisualEncoder', 'VisualEncoderLayer', 'group_self_attn_mask',
    'refine_reference', 'scale_by_valid_ratios',
    'multi_scale_deformable_attn_sparse', 'multi_scale_deformable_attn_atlas',
    'AttentionOutputOnly', 'attention_outputs_only', 'CPU_DROPOUTS',
    'PCG64Dropout', 'keep_mask', 'use_cpu_dropout'
]
