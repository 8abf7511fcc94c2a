# MonoDGP without Mixup3D (everything else as monodgp_kitti.py; Table 4's
# full row minus Mixup3D, not a row of the paper).
_base_ = ['../monodgp_kitti.py']
train_dataloader = dict(dataset=dict(pipeline={{_base_.train_pipeline_no_mixup}}))
