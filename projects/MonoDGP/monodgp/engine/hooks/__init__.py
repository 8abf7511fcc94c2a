# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Training-robustness hooks: non-finite losses, Ctrl-C, mid-epoch resume,
foreign checkpoints."""
from .checkpoint_match_hook import CheckpointMatchHook
from .interrupt_checkpoint_hook import (InterruptCheckpointHook,
                                        worker_init_ignoring_sigint)
from .mid_epoch_resume_hook import (MidEpochResumeHook, get_rng_state,
                                    set_rng_state)
from .nonfinite_loss_hook import (NonFiniteLossError, NonFiniteLossHook,
                                  nonfinite_terms)

__all__ = [
    'CheckpointMatchHook', 'InterruptCheckpointHook',
    'worker_init_ignoring_sigint', 'MidEpochResumeHook', 'get_rng_state',
    'set_rng_state', 'NonFiniteLossError', 'NonFiniteLossHook',
    'nonfinite_terms'
]
