# MonoDGP on KITTI, official settings (configs/monodgp.yaml of
# https://github.com/PuFanqi23/MonoDGP). Every deviation from the official
# yaml carries an "# official: ..." comment.
_base_ = [
    './_base_/monodgp_r50.py',
    './_base_/datasets/kitti-mono3d-monodgp.py',
    './_base_/schedules/monodgp-250e.py',
    './_base_/default_runtime.py',
]
custom_imports = dict(
    imports=['projects.MonoDGP.monodgp'], allow_failed_imports=False)

default_hooks = dict(
    checkpoint=dict(save_best='Kitti metric/pred_instances_3d/KITTI/'
                    'Car_3D_AP40_moderate_strict'))
# resumes mid-epoch with the same data order (MidEpochResumeHook)
train_dataloader = dict(sampler=dict(type='ResumableSampler', shuffle=True))
vis_backends = [dict(type='LocalVisBackend'), dict(type='TensorboardVisBackend')]
visualizer = dict(
    type='Det3DLocalVisualizer', vis_backends=vis_backends, name='visualizer')
