# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Training-robustness hooks (non-finite losses, Ctrl-C, mid-epoch resume,
foreign checkpoints) and the conv + batch-norm folding of testing."""
from .checkpoint_match_hook import MonoDGPCheckpointMatchHook
from .fuse_conv_bn_hook import MonoDGPFuseConvBNHook
from .interrupt_checkpoint_hook import (MonoDGPInterruptCheckpointHook,
                                        interrupt_safe_worker_init)
from .mid_epoch_resume_hook import MonoDGPMidEpochResumeHook
from .nonfinite_loss_hook import (NonFiniteLossError, MonoDGPNonFiniteLossHook,
                                  nonfinite_terms)

__all__ = [
    'MonoDGPCheckpointMatchHook', 'MonoDGPFuseConvBNHook',
    'MonoDGPInterruptCheckpointHook',
    'interrupt_safe_worker_init', 'MonoDGPMidEpochResumeHook',
    'NonFiniteLossError',
    'MonoDGPNonFiniteLossHook', 'nonfinite_terms'
]
