# Segment-threshold table: segment embeddings at RSH probability > 0.5
_base_ = ['../monodgp_kitti.py']
model = dict(region_seg_head=dict(seg_threshold=0.5))
