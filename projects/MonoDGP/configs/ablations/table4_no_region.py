# Table 4, row 5: Mixup3D + decoupled query + geometry error, without the
# region segmentation head (no enhancement, no segment mask, no Dice loss).
_base_ = ['../monodgp_kitti.py']
model = dict(region_seg_head=None, bbox_head=dict(loss_region=None))
