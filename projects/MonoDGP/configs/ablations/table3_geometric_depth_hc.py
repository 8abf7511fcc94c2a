# Table 3, Geometric Depth (h_c): f * H / h_c, h_c predicted (see GeometryErrorCoder)
_base_ = ['../monodgp_kitti.py']
model = dict(bbox_head=dict(bbox_coder=dict(depth_mode='geometry_center')))
