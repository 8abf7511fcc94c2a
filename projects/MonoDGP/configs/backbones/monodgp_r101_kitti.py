# MonoDGP with a ResNet-101 backbone; the input projection's channels follow
# from the backbone (MonoDGP infers them), nothing else changes.
_base_ = ['../monodgp_kitti.py']
model = dict(
    backbone=dict(
        depth=101,
        init_cfg=dict(
            type='Pretrained', checkpoint='torchvision://resnet101')))
