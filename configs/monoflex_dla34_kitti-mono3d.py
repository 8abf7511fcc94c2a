# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""MonoFlex (DLA-34) on MonoDGP's KITTI data and metric.

mmdet3d 1.4.0 ships ``MonoFlexHead`` and ``MonoFlexCoder`` but no config
(its metafile names ``monoflex_dla34_pytorch_dlaneck_gn-all_2x4_6x_kitti-
mono3d.py``: DLA-34 + DLANeck with GroupNorm everywhere, 2 GPUs x 4 images,
72 epochs, Adam). This config is written from that name, the head's and
coder's 1.x defaults and the MonoFlex paper (Zhang et al., CVPR 2021).

Settings that are guesses (no official mmdet3d 1.x config to check against):

* head layout ``group_reg_dims`` = 2D box (4), centre offset (2),
  10 keypoints (20), keypoint-depth uncertainty (3), dimensions (3),
  4 orientation bins (8 + 8), depth (1), depth uncertainty (1): taken from
  the slicing in ``MonoFlexCoder.decode``; one 256-channel 3x3 branch each.
* edge fusion on the heatmap and the centre offsets
  (``edge_fusion_inds=[(1, 0)]``), ``edge_heatmap_ratio=1/8``.
* coder priors from the official MonoFlex code: depth ``exp`` mode with
  reference (26.494627, 16.05988), range [0.1, 100], dimension means / stds,
  reordered to mmdet3d's class order (Pedestrian, Cyclist, Car).
* optimiser Adam lr 3e-4 (paper: AdamW 3e-4), 72 epochs with a x0.1 step
  at epoch 50 (SMOKE's 6x schedule), batch 8 (2 x 4).
* augmentation: horizontal flip only (paper), no resize: the images keep
  their size and ``Det3DDataPreprocessor`` pads them to a multiple of 32.
  SMOKE's ``AffineResize`` is not used because ``MonoFlexHead`` reads
  ``cam2img`` but not ``trans_mat``.
* scored as mmdet3d's ``KittiMetric`` scores (``MonoDGPKittiMetric`` with
  ``protocol='mmdet3d'``: BEV / 3D AP on CPUs too).

Known mmdet3d 1.4.0 defects, left in place (this file cannot fix code):
``MonoFlexHead.loss`` calls ``self.loss`` instead of ``self.loss_by_feat``
(infinite recursion) and ``MonoFlexHead.predict`` calls ``self(x)`` without
the image metas ``forward`` needs, so ``tools/train.py`` / ``tools/test.py``
fail with this config; ``tools/analysis_tools/benchmark.py``
(``projects.MonoDGP.benchmarks.model_calls``) drives ``forward`` /
``predict_by_feat`` / ``loss_by_feat`` directly. ``MonoFlexCoder.decode_dims``
(linear mode) computes ``offset * mean + std``, not ``offset * std + mean``.
The ImageNet-pretrained DLA-34 stays an ``init_cfg``.
"""
_base_ = [
    'mmdet3d::_base_/datasets/kitti-mono3d.py',
    'mmdet3d::_base_/default_runtime.py'
]
custom_imports = dict(
    imports=['projects.MonoDGP.monodgp'], allow_failed_imports=False)

data_root = 'data/kitti/'
backend_args = None

model = dict(
    type='SingleStageMono3DDetector',
    data_preprocessor=dict(
        type='Det3DDataPreprocessor',
        mean=[123.675, 116.28, 103.53],
        std=[58.395, 57.12, 57.375],
        bgr_to_rgb=True,
        pad_size_divisor=32),
    backbone=dict(
        type='DLANet',
        depth=34,
        in_channels=3,
        norm_cfg=dict(type='GN', num_groups=32),
        init_cfg=dict(
            type='Pretrained',
            checkpoint='http://dl.yf.io/dla/models/imagenet/dla34-ba72cf86.pth'
        )),
    neck=dict(
        type='DLANeck',
        in_channels=[16, 32, 64, 128, 256, 512],
        start_level=2,
        end_level=5,
        norm_cfg=dict(type='GN', num_groups=32)),
    bbox_head=dict(
        type='MonoFlexHead',
        num_classes=3,
        in_channels=64,
        use_edge_fusion=True,
        edge_fusion_inds=[(1, 0)],
        edge_heatmap_ratio=1 / 8,
        stacked_convs=0,
        feat_channels=64,
        use_direction_classifier=False,
        diff_rad_by_sin=False,
        pred_attrs=False,
        pred_velo=False,
        dir_offset=0,
        strides=None,
        group_reg_dims=((4, ), (2, ), (20, ), (3, ), (3, ), (8, 8), (1, ),
                        (1, )),
        cls_branch=(256, ),
        reg_branch=((256, ), ) * 8,
        num_attrs=0,
        bbox_code_size=7,
        dir_branch=(),
        attr_branch=(),
        bbox_coder=dict(
            type='MonoFlexCoder',
            depth_mode='exp',
            base_depth=(26.494627, 16.05988),
            depth_range=[0.1, 100],
            combine_depth=True,
            uncertainty_range=[-10, 10],
            # (l, h, w) means then stds: Pedestrian, Cyclist, Car
            base_dims=((0.8423, 1.7607, 0.6602, 0.2349, 0.1133, 0.1427),
                       (1.7635, 1.7372, 0.5968, 0.1766, 0.0948, 0.1242),
                       (3.8840, 1.5261, 1.6286, 0.4259, 0.1367, 0.1022)),
            dims_mode='linear',
            multibin=True,
            num_dir_bins=4,
            # 0, pi/2, pi, -pi/2 (an `import math` would make this a lazy config)
            bin_centers=[0, 1.5707963267948966, 3.141592653589793,
                         -1.5707963267948966],
            bin_margin=0.5235987755982988,  # pi / 6
            code_size=7),
        conv_bias=True,
        dcn_on_last_conv=False),
    train_cfg=None,
    test_cfg=dict(topK=100, local_maximum_kernel=3, max_per_img=100))

train_pipeline = [
    dict(type='LoadImageFromFileMono3D', backend_args=backend_args),
    dict(
        type='LoadAnnotations3D',
        with_bbox=True,
        with_label=True,
        with_attr_label=False,
        with_bbox_3d=True,
        with_label_3d=True,
        with_bbox_depth=True),
    dict(type='RandomFlip3D', flip_ratio_bev_horizontal=0.5),
    dict(
        type='Pack3DDetInputs',
        keys=[
            'img', 'gt_bboxes', 'gt_bboxes_labels', 'gt_bboxes_3d',
            'gt_labels_3d', 'centers_2d', 'depths'
        ]),
]
test_pipeline = [
    dict(type='LoadImageFromFileMono3D', backend_args=backend_args),
    dict(type='Pack3DDetInputs', keys=['img'])
]
train_dataloader = dict(
    batch_size=4,
    num_workers=4,
    dataset=dict(data_root=data_root, pipeline=train_pipeline))
val_dataloader = dict(dataset=dict(data_root=data_root,
                                   pipeline=test_pipeline))
test_dataloader = val_dataloader
# mmdet3d's KittiMetric scoring (protocol='mmdet3d': projected 3D boxes
# as 2D boxes), with BEV / 3D AP on CPUs too
val_evaluator = dict(
    type='MonoDGPKittiMetric', ann_file=data_root + 'kitti_infos_val.pkl',
    metric='bbox', protocol='mmdet3d')
test_evaluator = val_evaluator

max_epochs = 72
train_cfg = dict(
    type='EpochBasedTrainLoop', max_epochs=max_epochs, val_interval=5)
val_cfg = dict(type='ValLoop')
test_cfg = dict(type='TestLoop')
param_scheduler = [
    dict(
        type='MultiStepLR',
        begin=0,
        end=max_epochs,
        by_epoch=True,
        milestones=[50],
        gamma=0.1)
]
optim_wrapper = dict(
    type='OptimWrapper', optimizer=dict(type='Adam', lr=3e-4), clip_grad=None)
auto_scale_lr = dict(enable=False, base_batch_size=8)  # 2 GPUs x 4
find_unused_parameters = True
