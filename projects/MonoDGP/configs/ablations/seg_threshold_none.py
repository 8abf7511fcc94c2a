# Segment-threshold table, w/o: RSH enhancement kept, no segment embeddings
_base_ = ['../monodgp_kitti.py']
model = dict(region_seg_head=dict(seg_threshold=None))
