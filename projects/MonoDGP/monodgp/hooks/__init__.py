# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Training-robustness hooks: non-finite losses, Ctrl-C, mid-epoch resume,
foreign checkpoints."""
from ..checkpoint_match import (CheckpointMatchHook, ForeignCheckpointError,
                                check_checkpoint_matches)
from .interrupt_checkpoint_hook import (InterruptCheckpointHook,
                                        worker_init_ignoring_sigint)
from .mid_epoch_resume import (MidEpochResumeHook, ResumableSampler,
                               get_rng_state, set_rng_state)
from .nonfinite_loss_hook import (NonFiniteLossError, NonFiniteLossHook,
                                  nonfinite_terms)

__all__ = [
    'CheckpointMatchHook', 'ForeignCheckpointError',
    'check_checkpoint_matches', 'InterruptCheckpointHook',
    'worker_init_ignoring_sigint',
    'MidEpochResumeHook', 'ResumableSampler', 'get_rng_state',
    'set_rng_state', 'NonFiniteLossError', 'NonFiniteLossHook',
    'nonfinite_terms'
]
