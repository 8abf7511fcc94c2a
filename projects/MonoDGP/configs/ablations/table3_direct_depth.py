# Table 3, Direct Depth: MonoDETR's 1 / sigmoid(x) - 1
_base_ = ['../monodgp_kitti.py']
model = dict(bbox_head=dict(bbox_coder=dict(depth_mode='direct')))
