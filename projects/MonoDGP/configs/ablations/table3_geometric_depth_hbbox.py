# Table 3, Geometric Depth (h_bbox): f * H / h_bbox, no error term
_base_ = ['../monodgp_kitti.py']
model = dict(bbox_head=dict(bbox_coder=dict(depth_mode='geometry')))
