# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Waymo front-camera (``fov_image_based``) data for MonoDGP.

After mmdet3d's ``configs/_base_/datasets/waymoD3-fov-mono3d-3class.py``
(train on every third frame, full val) and the MonoDGP KITTI pipelines
(``kitti-mono3d-monodgp.py``), with the 768x512 input the MonoDGP authors
used for Waymo (official issue #9). Waymo camera instances have no
truncation / occlusion: :class:`MonoDGPWaymoDataset` fills 0, so the KITTI
level rule of ``MonoDGPLabelFilter`` reduces to the 25 px box-height rule.
"""
dataset_type = 'MonoDGPWaymoDataset'
data_root = 'data/waymo/kitti_format/'
# the order of mmdet3d's D3 config and of the MonoDGP KITTI head (3 logits)
class_names = ['Pedestrian', 'Cyclist', 'Car']
# the paper's Waymo table is the vehicle category only
train_classes = ['Car']
metainfo = dict(classes=class_names)
input_modality = dict(use_lidar=False, use_camera=True)
backend_args = None
input_size = (768, 512)  # (w, h); official KITTI: 1280x384
max_objs = 50
train_load_interval = 3  # the DEVIANT split: 52,386 train images
data_prefix = dict(
    pts='training/velodyne',
    CAM_FRONT='training/image_0',
    CAM_FRONT_LEFT='training/image_1',
    CAM_FRONT_RIGHT='training/image_2',
    CAM_SIDE_LEFT='training/image_3',
    CAM_SIDE_RIGHT='training/image_4')

# the pipelines of kitti-mono3d-monodgp.py, at 768x512
gt_keys = [
    'gt_bboxes', 'gt_bboxes_labels', 'gt_bboxes_3d', 'gt_labels_3d',
    'centers_2d', 'depths'
]
load_pipeline = [
    dict(type='MonoDGPLoadImageFromFile', backend_args=backend_args),
    dict(
        type='LoadAnnotations3D',
        with_bbox=True,
        with_label=True,
        with_attr_label=False,
        with_bbox_3d=True,
        with_label_3d=True,
        with_bbox_depth=True),
    dict(type='MonoDGPLoadLabelFields'),
]
train_pipeline = load_pipeline + [
    dict(type='MonoDGPPhotoMetricDistortion'),
    dict(type='MonoDGPRandomFlip3D', flip_ratio_bev_horizontal=0.5),
    dict(
        type='Mixup3D',
        prob=0.5,
        max_objs=max_objs,
        pre_transform=load_pipeline),
    dict(type='MonoDGPAlphaTarget'),
    # truncated/occluded are 0 on Waymo: only the 25 px height rule remains
    dict(
        type='MonoDGPLabelFilter',
        min_depth=2.0,
        max_depth=65.0,
        partner_max_depth=False,
        keep_labels=[class_names.index(name) for name in train_classes]),
    dict(
        type='MonoDGPAffineResize',
        input_size=input_size,
        random_crop=0.5,
        scale=0.05,
        shift=0.05),
    dict(type='MonoDGPRegionMask'),
    dict(type='MonoDGPCenterFilter', max_objs=max_objs),
    dict(
        type='PackMonoDGPInputs',
        keys=['img'] + gt_keys + ['alphas', 'gt_region_mask']),
]
test_pipeline = [
    dict(type='LoadImageFromFileMono3D', backend_args=backend_args),
    dict(type='MonoDGPAffineResize', input_size=input_size, random_crop=0.0),
    dict(type='PackMonoDGPInputs', keys=['img'] + gt_keys),
]
_dataset = dict(
    type=dataset_type,
    data_root=data_root,
    data_prefix=data_prefix,
    modality=input_modality,
    load_type='fov_image_based',
    metainfo=metainfo,
    box_type_3d='Camera',
    cam_sync_instances=True,
    backend_args=backend_args)
train_dataloader = dict(
    batch_size=8,
    num_workers=4,
    persistent_workers=True,
    # resumes mid-epoch with the same data order (MonoDGPMidEpochResumeHook)
    sampler=dict(type='MonoDGPResumableSampler', shuffle=True),
    dataset=dict(
        ann_file='waymo_infos_train.pkl',
        pipeline=train_pipeline,
        test_mode=False,
        load_interval=train_load_interval,
        **_dataset))
val_dataloader = dict(
    batch_size=8,
    num_workers=4,
    persistent_workers=True,
    drop_last=False,
    sampler=dict(type='DefaultSampler', shuffle=False),
    dataset=dict(
        ann_file='waymo_infos_val.pkl',
        pipeline=test_pipeline,
        test_mode=True,
        load_eval_anns=False,
        **_dataset))
test_dataloader = val_dataloader

val_evaluator = dict(
    type='MonoDGPWaymoMetric',
    ann_file=data_root + 'waymo_infos_val.pkl',
    cam_sync_instances=True,
    vehicle_iou_thrs=(0.7, 0.5),
    backend_args=backend_args)
test_evaluator = val_evaluator

vis_backends = [dict(type='LocalVisBackend')]
visualizer = dict(
    type='Det3DLocalVisualizer', vis_backends=vis_backends, name='visualizer')
