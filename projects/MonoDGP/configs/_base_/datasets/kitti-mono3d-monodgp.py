# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
# KITTI monocular 3D detection data for MonoDGP, after the official
# configs/monodgp.yaml (https://github.com/PuFanqi23/MonoDGP) and mmdet3d's
# configs/_base_/datasets/kitti-mono3d.py. The components are registered by
# the plugin: the top-level configs (../../monodgp_kitti.py) set
# custom_imports = dict(imports=['projects.MonoDGP.monodgp']).
#
# The images stay BGR uint8 up to the model, whose data_preprocessor
# (../monodgp_r50.py) makes the official RGB / 255 then ImageNet mean / std.
dataset_type = 'MonoDGPKittiDataset'
data_root = 'data/kitti/'
class_names = ['Pedestrian', 'Cyclist', 'Car']  # 3 logits, as official
# classes that become training targets: the official writelist is ['Car']
train_classes = ['Car']
input_modality = dict(use_lidar=False, use_camera=True)
metainfo = dict(classes=class_names)
backend_args = None

input_size = (1280, 384)  # (w, h) of the network input
max_objs = 50  # objects per image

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
    dict(type='MonoDGPLoadLabelFields'),  # truncation, occlusion
]
train_pipeline = load_pipeline + [
    dict(type='MonoDGPPhotoMetricDistortion'),  # official aug_pd: True
    dict(type='MonoDGPRandomFlip3D', flip_ratio_bev_horizontal=0.5),
    # the partner is loaded by load_pipeline: no photometric distortion
    dict(
        type='Mixup3D',
        prob=0.5,
        max_objs=max_objs,
        pre_transform=load_pipeline),
    dict(type='MonoDGPAlphaTarget'),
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
    # as official, a box that ends left of / above the input paints almost
    # the whole width / height (a negative slice end); True: nothing
    dict(type='MonoDGPRegionMask', clip_both_ends=False),
    dict(type='MonoDGPCenterFilter', max_objs=max_objs),
    dict(
        type='PackMonoDGPInputs',
        keys=['img'] + gt_keys + ['alphas', 'gt_region_mask']),
]
# mmdet3d's names for the loader (its inferencer swaps that step) and
# LoadAnnotations3D (its browse_dataset.py inserts it here without --aug);
# the ground-truth keys are packed only when such a step loaded them
test_pipeline = [
    dict(type='LoadImageFromFileMono3D', backend_args=backend_args),
    dict(type='MonoDGPAffineResize', input_size=input_size, random_crop=0.0),
    dict(type='PackMonoDGPInputs', keys=['img'] + gt_keys),
]

train_dataloader = dict(
    batch_size=8,
    num_workers=4,
    persistent_workers=True,
    # resumes mid-epoch with the same data order (MonoDGPMidEpochResumeHook)
    sampler=dict(type='MonoDGPResumableSampler', shuffle=True),
    dataset=dict(
        type=dataset_type,
        data_root=data_root,
        ann_file='kitti_infos_train.pkl',
        data_prefix=dict(img='training/image_2'),
        pipeline=train_pipeline,
        modality=input_modality,
        load_type='fov_image_based',
        test_mode=False,
        metainfo=metainfo,
        box_type_3d='Camera',
        use_label_2d_boxes=True,
        # as official: frames left without targets are trained on too;
        # mmdet3d's default True draws another frame instead
        filter_empty_gt=False,
        # centre target P2 . X / z and depth target z, as the official
        # Calibration.rect_to_img; 'homogeneous': mmdet3d's points_cam2img
        # (divide by z + P2[2, 3], depth target z + P2[2, 3])
        center_projection='camera_z',
        backend_args=backend_args))
val_dataloader = dict(
    batch_size=8,  # official: 8 for val too; mmdet3d's mono configs: 1
    num_workers=4,
    persistent_workers=True,
    drop_last=False,
    sampler=dict(type='DefaultSampler', shuffle=False),
    dataset=dict(
        type=dataset_type,
        data_root=data_root,
        ann_file='kitti_infos_val.pkl',
        data_prefix=dict(img='training/image_2'),
        pipeline=test_pipeline,
        modality=input_modality,
        load_type='fov_image_based',
        test_mode=True,
        metainfo=metainfo,
        box_type_3d='Camera',
        backend_args=backend_args))
test_dataloader = val_dataloader

val_evaluator = dict(
    # mmdet3d's KittiMetric, with submission files named by frame id
    type='MonoDGPKittiMetric',
    ann_file=data_root + 'kitti_infos_val.pkl',
    metric='bbox',
    # the official tester's result files: the network's own 2D boxes and
    # alpha, every detection, 2 decimals; protocol='mmdet3d' scores as
    # mmdet3d's KittiMetric (projected 3D boxes as the 2D boxes, boxes
    # outside the image dropped), the protocol of the SMOKE / PGD /
    # MonoFlex configs
    protocol='official',
    # official: evaluates its writelist (Car) only; here every class of
    # class_names (the Car values are the same)
    backend_args=backend_args)
test_evaluator = val_evaluator

vis_backends = [dict(type='LocalVisBackend')]
visualizer = dict(
    type='Det3DLocalVisualizer', vis_backends=vis_backends, name='visualizer')

# train pipeline of the "w/o Mixup3D" rows of the paper's Table 4
train_pipeline_no_mixup = [
    t for t in train_pipeline if t['type'] != 'Mixup3D'
]
# train pipeline of monodgp_kitti_3class.py: every class is a target
train_pipeline_3class = [
    dict(t, keep_labels=None) if t['type'] == 'MonoDGPLabelFilter' else t
    for t in train_pipeline
]
