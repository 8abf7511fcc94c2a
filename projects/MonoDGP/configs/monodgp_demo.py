# MonoDGP on the bundled synthetic demo data
# (tools/dataset_converters/create_demo_data.py), sized to train on 2 CPU
# cores in about 15 minutes: the same components as monodgp_kitti.py, with a
# 384x128 input (1280x384 official: 10x fewer pixels), a half-width
# ResNet-18 trained from scratch (no pretrained download in the demo),
# narrower and shallower transformers, fewer query groups, no photometric
# distortion / Mixup3D / random crop and a short cosine schedule. Numbers
# from this config are for the synthetic demo set only.
# The parts of monodgp_kitti.py, not the file: its official decode
# (original_mapping='image_size') is exact only at the official input size.
_base_ = [
    './_base_/monodgp_r50.py',
    './_base_/datasets/kitti-mono3d-monodgp.py',
    './_base_/schedules/monodgp-250e.py',
    './_base_/default_runtime.py',
]
custom_imports = dict(
    imports=['projects.MonoDGP.monodgp'], allow_failed_imports=False)

data_root = 'data/demo_kitti/'
input_size = (384, 128)  # official: (1280, 384)
num_groups = 3  # official: 11 (550 queries make the decoder's self-attention
# 13x dearer on CPU)
class_names = ['Pedestrian', 'Cyclist', 'Car']
train_classes = ['Car']  # as official (its writelist)
gt_keys = [
    'gt_bboxes', 'gt_bboxes_labels', 'gt_bboxes_3d', 'gt_labels_3d',
    'centers_2d', 'depths'
]
load_pipeline = [
    dict(type='MonoDGPLoadImageFromFile'),
    dict(
        type='LoadAnnotations3D',
        with_bbox=True,
        with_label=True,
        with_bbox_3d=True,
        with_label_3d=True,
        with_bbox_depth=True),
    dict(type='MonoDGPLoadLabelFields'),
]
train_pipeline = [
    *load_pipeline,
    # official: MonoDGPPhotoMetricDistortion here and Mixup3D (prob 0.5)
    # after the flip; left out, as the random crop below: the short
    # schedule underfits (train AP ~ val AP) and the distortion is a large
    # part of a sample's loading time
    dict(type='MonoDGPRandomFlip3D', flip_ratio_bev_horizontal=0.5),
    dict(type='MonoDGPAlphaTarget'),
    dict(
        type='MonoDGPLabelFilter',
        min_depth=2.0,
        max_depth=65.0,
        keep_labels=[class_names.index(name) for name in train_classes]),
    dict(type='MonoDGPAffineResize', input_size=input_size,
         random_crop=0.0),  # official: 0.5
    dict(type='MonoDGPRegionMask'),
    dict(type='MonoDGPCenterFilter', max_objs=50),
    dict(
        type='PackMonoDGPInputs',
        keys=['img'] + gt_keys + ['alphas', 'gt_region_mask']),
]
test_pipeline = [  # mmdet3d's loader name, as kitti-mono3d-monodgp.py
    dict(type='LoadImageFromFileMono3D'),
    dict(type='MonoDGPAffineResize', input_size=input_size, random_crop=0.0),
    dict(type='PackMonoDGPInputs', keys=['img'] + gt_keys),
]

# Demo-sized network: every MonoDGP component, narrower and shallower.
embed_dims = 128  # official: 256
num_layers = 2  # official: 3 (encoder, 2D decoder, 3D decoder)
# official dropout 0.1 everywhere; none here: the short schedule underfits
# and the Bernoulli masks cost CPU time
ffn_cfg = dict(embed_dims=embed_dims, feedforward_channels=256, ffn_drop=0.0)
attn_cfg = dict(embed_dims=embed_dims, num_heads=8, dropout=0.0)
# official: 4 sampling points; 2 make a CPU step cheaper (the sparse
# sampler's backward is its largest cost)
deform_cfg = dict(
    embed_dims=embed_dims, num_levels=4, num_points=2, dropout=0.0)
model = dict(
    num_groups=num_groups,  # official: 11
    # official: ImageNet ResNet-50 with frozen stem, layer1 and BN; here a
    # half-width ResNet-18 trained from scratch (no pretrained download in
    # the demo), so nothing is frozen and BN learns
    backbone=dict(
        depth=18,
        base_channels=32,
        frozen_stages=-1,
        norm_cfg=dict(type='BN', requires_grad=True),
        norm_eval=False,
        init_cfg=None),
    neck=dict(out_channels=embed_dims),
    region_seg_head=dict(embed_dims=embed_dims),
    depth_predictor=dict(
        embed_dims=embed_dims,
        encoder=dict(
            layer_cfg=dict(self_attn_cfg=attn_cfg, ffn_cfg=ffn_cfg))),
    positional_encoding=dict(num_feats=embed_dims // 2),
    encoder=dict(
        num_layers=num_layers,
        layer_cfg=dict(self_attn_cfg=deform_cfg, ffn_cfg=ffn_cfg)),
    decoder=dict(
        num_layers=num_layers,
        layer_cfg=dict(
            self_attn_cfg=attn_cfg, cross_attn_cfg=deform_cfg,
            ffn_cfg=ffn_cfg)),
    decoder_3d=dict(
        num_layers=num_layers,
        layer_cfg=dict(
            depth_cross_attn_cfg=attn_cfg, self_attn_cfg=attn_cfg,
            cross_attn_cfg=deform_cfg, ffn_cfg=ffn_cfg)),
    bbox_head=dict(
        embed_dims=embed_dims,
        num_layers=num_layers),
)

train_dataloader = dict(
    batch_size=4,  # official: 8 (more, smaller steps in the same time)
    num_workers=1,
    persistent_workers=True,
    dataset=dict(data_root=data_root, pipeline=train_pipeline))
val_dataloader = dict(
    batch_size=8,
    num_workers=1,
    persistent_workers=True,
    dataset=dict(data_root=data_root, pipeline=test_pipeline))
test_dataloader = val_dataloader
val_evaluator = dict(ann_file=data_root + 'kitti_infos_val.pkl')
test_evaluator = val_evaluator

max_epochs = 22  # official: 250 (the most that fits 15 minutes on 2 cores;
# more epochs score more, see docs/demo.md)
train_cfg = dict(max_epochs=max_epochs, val_interval=max_epochs)
# official: its own AdamW (MonoDGPAdamW) at lr 2e-4; this recipe was tuned
# with torch's AdamW, whose fused CPU kernel tools/demo.py turns on
optim_wrapper = dict(optimizer=dict(type='AdamW', lr=2e-3))
warmup_epochs = 2  # linear warm-up, 100 iterations (official: none)
# official: x0.5 at epochs 85, 125, 165 and 205; a cosine decay
# suits a short run better
param_scheduler = [
    dict(type='LinearLR', start_factor=0.1, by_epoch=True, begin=0,
         end=warmup_epochs, convert_to_iter_based=True),
    dict(type='CosineAnnealingLR', by_epoch=True, begin=warmup_epochs,
         end=max_epochs, T_max=max_epochs - warmup_epochs, eta_min=1e-5,
         convert_to_iter_based=True)
]
default_hooks = dict(logger=dict(interval=10))
