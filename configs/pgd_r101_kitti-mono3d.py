# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""PGD (mmdet3d 1.4.0's own config) on MonoDGP's KITTI data and metric.

Differences from ``mmdet3d::pgd/pgd_r101-caffe_fpn_head-gn_4xb3-4x_kitti-mono3d.py``:

* ``data_root='data/kitti/'`` with MonoDGP's info files, scored as
  mmdet3d's ``KittiMetric`` scores (``MonoDGPKittiMetric`` with
  ``protocol='mmdet3d'``, whose CPU rotated IoU gives BEV / 3D AP without
  CUDA; ``custom_imports`` registers it).
* Pipeline pitfall: ``mmdet.Resize`` rescales the image and
  2D boxes but not ``cam2img`` / ``centers_2d`` (a factor of up to 1.0135 on
  KITTI). It is replaced by mmdet3d's ``Resize3D``, which rescales both. The
  ``RandomFlip3D`` / ``cam2img[0][3]`` pitfall is left as in mmdet3d.
* The caffe ResNet-101 stays an ``init_cfg``; offline runs and tests set
  ``model.backbone.init_cfg=None``.
"""
_base_ = [
    'mmdet3d::pgd/pgd_r101-caffe_fpn_head-gn_4xb3-4x_kitti-mono3d.py'
]
custom_imports = dict(
    imports=['projects.MonoDGP.monodgp'], allow_failed_imports=False)

data_root = 'data/kitti/'
backend_args = None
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
    # mmdet3d: mmdet.Resize, which leaves cam2img and centers_2d unscaled
    dict(type='Resize3D', scale=(1242, 375), keep_ratio=True),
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
    # mmdet3d: mmdet.Resize(scale_factor=1.0), a no-op kept for scale_factor
    dict(type='Resize3D', scale_factor=1.0),
    dict(type='Pack3DDetInputs', keys=['img'])
]
train_dataloader = dict(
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
