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
vis_backends = [dict(type='LocalVisBackend'), dict(type='TensorboardVisBackend')]
visualizer = dict(
    type='Det3DLocalVisualizer', vis_backends=vis_backends, name='visualizer')
model = dict(
    bbox_head=dict(
        # official: normalised coordinates times the original image size
        # (exact only for the input's aspect ratio: 0.6 % off vertically at
        # 1280x384 on 1242x375); the coder's default decodes through the
        # packed trans_mat instead, exact for any input size
        bbox_coder=dict(original_mapping='image_size')))
