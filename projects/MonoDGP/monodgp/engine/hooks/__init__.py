# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Training-robustness hooks: non-finite losses, Ctrl-C, mid-epoch resume,
foreign checkpoints."""
from .checkpoint_match_hook import MonoDGPCheckpointMatchHook
from .interrupt_checkpoint_hook import (MonoDGPInterruptCheckpointHook,
                                        worker_init_ignoring_sigint)
from .mid_epoch_resume_hook import (MonoDGPMidEpochResumeHook, get_rng_state,
                                    set_rng_state)
from .nonfinite_loss_hook import (NonFiniteLossError, MonoDGPNonFiniteLossHook,
                                  nonfinite_terms)

__all__ = [
    'MonoDGPCheckpointMatchHook', 'MonoDGPInterruptCheckpointHook',
    'worker_init_ignoring_sigint', 'MonoDGPMidEpochResumeHook',
    'get_rng_state', 'set_rng_state', 'NonFiniteLossError',
    'MonoDGPNonFiniteLossHook', 'nonfinite_terms'
]
