# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Training machinery of the plugin: the runner with weights-only
checkpoints, checkpoint reading and checking, the hooks and the optimizer
(registered in mmdet3d's registries), and glibc's keeping of freed memory
for CPU training tools."""
from .checkpoint_loader import (CheckpointReadError, UnsafeCheckpointError,
                                from_weights_only, load_checkpoint_file,
                                to_weights_only)
from .checkpoint_match import ForeignCheckpointError, check_checkpoint_matches
from .freed_memory import keep_freed_memory
from .hooks import (MonoDGPCheckpointMatchHook, MonoDGPInterruptCheckpointHook,
                    MonoDGPMidEpochResumeHook, NonFiniteLossError,
                    MonoDGPNonFiniteLossHook)
from .monodgp_adamw import MonoDGPAdamW
from .runner import MonoDGPRunner, describe_checkpoint

__all__ = [
    'CheckpointReadError', 'UnsafeCheckpointError', 'from_weights_only',
    'load_checkpoint_file', 'to_weights_only', 'ForeignCheckpointError',
    'check_checkpoint_matches', 'keep_freed_memory',
    'MonoDGPCheckpointMatchHook',
    'MonoDGPInterruptCheckpointHook', 'MonoDGPMidEpochResumeHook',
    'NonFiniteLossError', 'MonoDGPNonFiniteLossHook', 'MonoDGPAdamW',
    'MonoDGPRunner', 'describe_checkpoint'
]
