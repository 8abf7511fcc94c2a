# Table 4, row 3: Mixup3D + decoupled query; no region segmentation, no
# geometry error (weighted fusion).
_base_ = ['../monodgp_kitti.py']
model = dict(
    region_seg_head=None,
    bbox_head=dict(loss_region=None, bbox_coder=dict(depth_mode='fusion')))
