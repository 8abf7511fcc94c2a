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
    './_base_/schedules/monodgp-250e.py',
    './_base_/default_runtime.py',
]
custom_imports = dict(
    imports=['projects.MonoDGP.monodgp'], allow_failed_imports=False)

auto_scale_lr = dict(enable=True)
default_hooks = dict(
    checkpoint=dict(save_best='Waymo metric/Vehicle/L1 AP3D@0.7'))
vis_backends = [dict(type='LocalVisBackend'), dict(type='TensorboardVisBackend')]
visualizer = dict(
    type='Det3DLocalVisualizer', vis_backends=vis_backends, name='visualizer')
