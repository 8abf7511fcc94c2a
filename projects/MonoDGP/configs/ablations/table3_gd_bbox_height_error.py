# Table 3, GD + Bbox Height Error: f * H / (h_bbox - h_err)
_base_ = ['../monodgp_kitti.py']
model = dict(bbox_head=dict(bbox_coder=dict(depth_mode='height2d_error')))
