# MonoDGP on KITTI, official settings (configs/monodgp.yaml of
# https://github.com/PuFanqi23/MonoDGP). Every deviation from the official
# yaml carries an "# official: ..." comment.
_base_ = [
    './_base_/monodgp_r50.py',
    './_base_/datasets/kitti-mono3d-monodgp.py',
    'mmdet3d::_base_/default_runtime.py',
]
custom_imports = dict(
    imports=['projects.MonoDGP.monodgp'], allow_failed_imports=False)

max_epochs = 250
train_cfg = dict(type='EpochBasedTrainLoop', max_epochs=max_epochs,
                 val_interval=1)
val_cfg = dict(type='ValLoop')
test_cfg = dict(type='TestLoop')

optim_wrapper = dict(
    type='OptimWrapper',
    # official: its own AdamW copy, whose decay is also scaled by the bias
    # correction; torch's AdamW decouples it
    optimizer=dict(type='AdamW', lr=2e-4, weight_decay=1e-4),
    # official: parameters whose name contains "bias" get no weight decay
    paramwise_cfg=dict(bias_decay_mult=0.0))
param_scheduler = [
    dict(
        type='MultiStepLR',
        by_epoch=True,
        begin=0,
        end=max_epochs,
        milestones=[85, 125, 165, 205],
        gamma=0.5)
]
# official: batch 8 on one GPU; `--auto-scale-lr` scales lr linearly
auto_scale_lr = dict(enable=False, base_batch_size=8)

default_hooks = dict(
    logger=dict(type='LoggerHook', interval=50),
    checkpoint=dict(
        type='CheckpointHook',
        interval=1,
        max_keep_ckpts=3,  # official: keeps only the last and the best
        save_best='Kitti metric/pred_instances_3d/KITTI/'
        'Car_3D_AP40_moderate_strict',
        rule='greater'))
custom_hooks = [
    # NaN / inf in the loss stops training naming the term (skip=True skips
    # such steps instead)
    dict(type='NonFiniteLossHook', skip=False),
    # Ctrl-C saves a checkpoint that `--resume` picks up
    dict(type='InterruptCheckpointHook'),
    # resume mid-epoch with the same data order and random state
    dict(type='MidEpochResumeHook'),
    # load_from / resume of a checkpoint of another model fails loudly
    dict(type='CheckpointMatchHook', min_ratio=0.5),
]
train_dataloader = dict(sampler=dict(type='ResumableSampler', shuffle=True))
vis_backends = [dict(type='LocalVisBackend'), dict(type='TensorboardVisBackend')]
visualizer = dict(
    type='Det3DLocalVisualizer', vis_backends=vis_backends, name='visualizer')
randomness = dict(seed=444)  # official random_seed: 444
