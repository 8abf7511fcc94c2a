# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""MonoDGP on the Waymo front camera (the paper's supplementary Waymo table).

Model and schedule as ``monodgp_kitti.py``; data from
``_base_/datasets/waymoD3-fov-mono3d-monodgp.py`` (every third train frame,
768x512 input). The authors scaled the lr linearly with the batch size
(official issue #9): ``auto_scale_lr`` is enabled with base batch size 8
(lr 2e-4 at batch 8, official); mmengine applies it when the runner is
started with ``--auto-scale-lr`` / ``cfg.auto_scale_lr.enable``.
"""
_base_ = [
    './_base_/monodgp_r50.py',
    './_base_/datasets/waymoD3-fov-mono3d-monodgp.py',
    'mmdet3d::_base_/default_runtime.py',
]
custom_imports = dict(
    imports=['projects.MonoDGP.monodgp'],
    allow_failed_imports=False)

# schedule and runtime of monodgp_kitti.py
max_epochs = 250
train_cfg = dict(type='EpochBasedTrainLoop', max_epochs=max_epochs,
                 val_interval=1)
val_cfg = dict(type='ValLoop')
test_cfg = dict(type='TestLoop')
optim_wrapper = dict(
    type='OptimWrapper',
    optimizer=dict(type='AdamW', lr=2e-4, weight_decay=1e-4),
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
auto_scale_lr = dict(enable=True, base_batch_size=8)
default_hooks = dict(
    logger=dict(type='LoggerHook', interval=50),
    checkpoint=dict(
        type='CheckpointHook',
        interval=1,
        max_keep_ckpts=3,
        save_best='Waymo metric/Vehicle/L1 AP3D@0.7',
        rule='greater'))
vis_backends = [dict(type='LocalVisBackend'), dict(type='TensorboardVisBackend')]
visualizer = dict(
    type='Det3DLocalVisualizer', vis_backends=vis_backends, name='visualizer')
randomness = dict(seed=444)
