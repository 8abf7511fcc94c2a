# mmdet3d's runtime plus MonoDGP's checkpointing and fault hooks.
_base_ = ['mmdet3d::_base_/default_runtime.py']
# checkpoints are read and written weights-only (no pickled code runs);
# trust_checkpoint = True reads a trusted file with the full pickle
runner_type = 'mmdet3d.MonoDGPRunner'
trust_checkpoint = False

default_hooks = dict(
    logger=dict(type='LoggerHook', interval=50),
    checkpoint=dict(
        type='CheckpointHook',
        interval=1,
        max_keep_ckpts=3,  # official: keeps only the last and the best
        rule='greater'))
custom_hooks = [
    # NaN / inf in the loss stops training naming the term (skip=True skips
    # such steps instead)
    dict(type='MonoDGPNonFiniteLossHook', skip=False),
    # Ctrl-C saves a checkpoint that `--resume` picks up
    dict(type='MonoDGPInterruptCheckpointHook'),
    # resume mid-epoch with the same data order and random state
    dict(type='MonoDGPMidEpochResumeHook'),
    # load_from / resume of a checkpoint of another model fails loudly
    dict(type='MonoDGPCheckpointMatchHook', min_ratio=0.5),
]
