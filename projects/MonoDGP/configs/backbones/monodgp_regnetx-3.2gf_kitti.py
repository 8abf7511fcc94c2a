# MonoDGP with a RegNetX-3.2GF backbone (mmdet.RegNet, strides 8/16/32).
_base_ = ['../monodgp_kitti.py']
model = dict(
    backbone=dict(
        _delete_=True,
        type='mmdet.RegNet',
        arch='regnetx_3.2gf',
        out_indices=(1, 2, 3),
        frozen_stages=1,
        norm_cfg=dict(type='BN', requires_grad=False),
        norm_eval=True,
        style='pytorch',
        init_cfg=dict(
            type='Pretrained', checkpoint='open-mmlab://regnetx_3.2gf')))
