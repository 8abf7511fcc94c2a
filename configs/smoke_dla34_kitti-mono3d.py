# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""SMOKE (mmdet3d 1.4.0's own config) on MonoDGP's KITTI data and metric.

Differences from ``mmdet3d::smoke/smoke_dla34_dlaneck_gn-all_4xb8-6x_kitti-mono3d.py``:

* ``data_root='data/kitti/'`` with MonoDGP's info files, scored as
  mmdet3d's ``KittiMetric`` scores (``MonoDGPKittiMetric`` with
  ``protocol='mmdet3d'``, whose CPU rotated IoU gives BEV / 3D AP without
  CUDA; ``custom_imports`` registers it), so the numbers compare with
  ``monodgp_kitti.py`` scored the same way.
* Pipeline pitfalls: SMOKE's ``AffineResize`` keeps
  ``cam2img`` and the head uses ``trans_mat``, which is correct; the
  remaining one, ``RandomFlip3D`` not negating ``cam2img[0][3]`` (about
  44.9 px on KITTI P2, mmdet3d #1603), needs a new transform and is left as
  in mmdet3d.
* The ImageNet-pretrained DLA-34 stays an ``init_cfg``; offline runs and
  tests set ``model.backbone.init_cfg=None``.
"""
_base_ = [
    'mmdet3d::smoke/smoke_dla34_dlaneck_gn-all_4xb8-6x_kitti-mono3d.py'
]
custom_imports = dict(
    imports=['projects.MonoDGP.monodgp'], allow_failed_imports=False)

data_root = 'data/kitti/'
train_dataloader = dict(dataset=dict(data_root=data_root))
val_dataloader = dict(dataset=dict(data_root=data_root))
test_dataloader = val_dataloader
# mmdet3d's KittiMetric scoring (protocol='mmdet3d': projected 3D boxes
# as 2D boxes), with BEV / 3D AP on CPUs too
val_evaluator = dict(
    type='MonoDGPKittiMetric', ann_file=data_root + 'kitti_infos_val.pkl',
    metric='bbox', protocol='mmdet3d')
test_evaluator = val_evaluator
