# Table 3, Weighted Fusion: mean of direct, geometric and depth-map depth
_base_ = ['../monodgp_kitti.py']
model = dict(bbox_head=dict(bbox_coder=dict(depth_mode='fusion')))
