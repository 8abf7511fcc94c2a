# MonoDGP trained on all three KITTI classes (the official code trains Cars
# only, through its writelist; issue #8 of the official repository).
_base_ = ['./monodgp_kitti.py']
train_dataloader = dict(
    dataset=dict(pipeline={{_base_.train_pipeline_3class}}))
