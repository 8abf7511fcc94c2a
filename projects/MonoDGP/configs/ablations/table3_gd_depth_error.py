# Table 3, GD + Depth Error: f * H / h_bbox + Z_err (= monodgp_kitti.py)
_base_ = ['../monodgp_kitti.py']
model = dict(bbox_head=dict(bbox_coder=dict(depth_mode='geometry_error')))
