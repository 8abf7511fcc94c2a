# Table 3, Depth Map: depth sampled from the predicted depth map
_base_ = ['../monodgp_kitti.py']
model = dict(bbox_head=dict(bbox_coder=dict(depth_mode='depth_map')))
