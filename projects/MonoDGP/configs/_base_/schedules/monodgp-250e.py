# MonoDGP's schedule (official configs/monodgp.yaml): AdamW, 250 epochs,
# lr x 0.5 at epochs 85 / 125 / 165 / 205, evaluation after every epoch.
max_epochs = 250
train_cfg = dict(type='EpochBasedTrainLoop', max_epochs=max_epochs,
                 val_interval=1)
val_cfg = dict(type='ValLoop')
test_cfg = dict(type='TestLoop')

optim_wrapper = dict(
    type='OptimWrapper',
    # the official AdamW (eps before the bias correction, decay scaled by
    # it); torch's decoupled one is type='AdamW'
    optimizer=dict(type='MonoDGPAdamW', lr=2e-4, weight_decay=1e-4),
    # as official: no weight decay for every parameter whose name contains
    # "bias" (also nn.MultiheadAttention's in_proj_bias, which mmengine's
    # bias_decay_mult, matching only ".bias", would decay)
    paramwise_cfg=dict(custom_keys={'bias': dict(decay_mult=0.0)}))
param_scheduler = [
    dict(
        type='MultiStepLR',
        by_epoch=True,
        begin=0,
        end=max_epochs,
        milestones=[85, 125, 165, 205],
        gamma=0.5)
]
# official: batch 8 on one GPU; `--auto-scale-lr` scales lr linearly
auto_scale_lr = dict(enable=False, base_batch_size=8)
randomness = dict(seed=444)  # official random_seed: 444
