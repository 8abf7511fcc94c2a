# Table 3, GD + Dim Height Error: f * (H + H_err) / h_bbox
_base_ = ['../monodgp_kitti.py']
model = dict(bbox_head=dict(bbox_coder=dict(depth_mode='height3d_error')))
