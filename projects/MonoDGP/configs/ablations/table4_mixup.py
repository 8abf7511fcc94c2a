# Table 4, row 2: baseline + Mixup3D.
_base_ = ['../monodgp_kitti.py']
model = dict(
    decoder=None,
    region_seg_head=None,
    bbox_head=dict(loss_region=None, bbox_coder=dict(depth_mode='fusion')))
