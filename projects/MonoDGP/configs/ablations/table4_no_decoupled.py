# Table 4, row 6: Mixup3D + region segmentation + geometry error, without
# the decoupled query (no 2D visual decoder; the 3D decoder starts from the
# learned queries and their positional part, as MonoDETR).
_base_ = ['../monodgp_kitti.py']
model = dict(decoder=None)
