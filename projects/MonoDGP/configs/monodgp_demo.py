# MonoDGP on the bundled synthetic demo data (tools/create_demo_data.py),
# sized to train on 2 CPU cores in about 15 minutes: the same components as
# monodgp_kitti.py, with a half-resolution input (640x192 instead of
# 1280x384: about 4x fewer pixels), a ResNet-18 trained from scratch (no
# pretrained download in the demo), fewer query groups and a short
# schedule. Numbers from this config are for the synthetic demo set only.
_base_ = ['./monodgp_kitti.py']

data_root = 'data/demo_kitti/'
input_size = (640, 192)  # official: (1280, 384)
class_names = ['Pedestrian', 'Cyclist', 'Car']
load_pipeline = [
    dict(type='MonoDGPLoadImageFromFile'),
    dict(
        type='MonoDGPLoadAnnotations3D',
        with_bbox=True,
        with_label=True,
        with_bbox_3d=True,
        with_label_3d=True,
        with_bbox_depth=True),
]
train_pipeline = [
    *load_pipeline,
    dict(type='MonoDGPPhotoMetricDistortion'),
    dict(type='MonoDGPRandomFlip3D', flip_ratio_bev_horizontal=0.5),
    dict(type='Mixup3D', prob=0.5, max_objs=50, pre_transform=load_pipeline),
    dict(type='MonoDGPAlphaTarget'),
    # the demo trains all three classes (official: Cars only)
    dict(type='MonoDGPLabelFilter', min_depth=2.0, max_depth=65.0),
    dict(type='MonoDGPAffineResize', input_size=input_size, random_crop=0.5,
         scale=0.05, shift=0.05),
    dict(type='MonoDGPRegionMask'),
    dict(type='MonoDGPCenterFilter', max_objs=50),
    dict(
        type='PackMonoDGPInputs',
        keys=[
            'img', 'gt_bboxes', 'gt_bboxes_labels', 'gt_bboxes_3d',
            'gt_labels_3d', 'centers_2d', 'depths', 'alphas',
            'gt_region_mask'
        ]),
]
test_pipeline = [
    dict(type='MonoDGPLoadImageFromFile'),
    dict(type='MonoDGPAffineResize', input_size=input_size, random_crop=0.0),
    dict(type='PackMonoDGPInputs', keys=['img']),
]

model = dict(
    num_groups=3,  # official: 11
    backbone=dict(depth=18, init_cfg=None),  # official: ImageNet ResNet-50
)

train_dataloader = dict(
    batch_size=4,  # official: 8
    num_workers=1,
    persistent_workers=True,
    dataset=dict(data_root=data_root, pipeline=train_pipeline))
val_dataloader = dict(
    batch_size=4,
    num_workers=1,
    persistent_workers=True,
    dataset=dict(data_root=data_root, pipeline=test_pipeline))
test_dataloader = val_dataloader
val_evaluator = dict(ann_file=data_root + 'kitti_infos_val.pkl')
test_evaluator = val_evaluator

max_epochs = 12  # official: 250
train_cfg = dict(max_epochs=max_epochs, val_interval=max_epochs)
optim_wrapper = dict(optimizer=dict(lr=4e-4))  # official: 2e-4 at batch 8
param_scheduler = [
    dict(type='MultiStepLR', by_epoch=True, begin=0, end=max_epochs,
         milestones=[10], gamma=0.5)
]
default_hooks = dict(logger=dict(interval=10))
