# Table 4, row 1 (MonoDETR-like baseline): no Mixup3D, no decoupled query
# (the 3D decoder starts from learned queries), no region segmentation, no
# geometry error (weighted fusion of direct, geometric and depth-map depth).
_base_ = ['../monodgp_kitti.py']
train_dataloader = dict(dataset=dict(pipeline={{_base_.train_pipeline_no_mixup}}))
model = dict(
    decoder=None,
    region_seg_head=None,
    bbox_head=dict(loss_region=None, bbox_coder=dict(depth_mode='fusion')))
