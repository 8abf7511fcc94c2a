# Table 4, row 4: Mixup3D + decoupled query + region segmentation; no
# geometry error (weighted fusion, = Table 3 "Weighted Fusion").
_base_ = ['../monodgp_kitti.py']
model = dict(bbox_head=dict(bbox_coder=dict(depth_mode='fusion')))
