# MonoDGP model (official settings: configs/monodgp.yaml of the official
# repository); the data, schedule and runtime are the other files of _base_/,
# which ../monodgp_kitti.py and ../monodgp_waymo.py put together.
embed_dims = 256
num_levels = 4
num_layers = 3  # encoder and both decoders
num_classes = 3
# LID depth bins of the depth predictor and of its depth-map loss
depth_bins = dict(num_bins=80, depth_min=1e-3, depth_max=60.0)
num_heading_bins = 12  # heading bins of the box coder and of its loss
ffn_cfg = dict(embed_dims=embed_dims, feedforward_channels=256, ffn_drop=0.1)

model = dict(
    type='MonoDGP',
    num_queries=50,
    num_groups=11,
    num_feature_levels=num_levels,
    group_attn_isolated=False,
    data_preprocessor=dict(
        type='Det3DDataPreprocessor',
        # official: RGB / 255, then ImageNet mean / std
        mean=[123.675, 116.28, 103.53],
        std=[58.395, 57.12, 57.375],
        bgr_to_rgb=True,
        pad_size_divisor=64),
    backbone=dict(
        type='mmdet.ResNet',
        depth=50,
        num_stages=4,
        out_indices=(1, 2, 3),
        frozen_stages=1,
        norm_cfg=dict(type='BN', requires_grad=False),
        norm_eval=True,
        style='pytorch',
        init_cfg=dict(type='Pretrained', checkpoint='torchvision://resnet50')),
    neck=dict(
        type='mmdet.ChannelMapper',
        kernel_size=1,
        out_channels=embed_dims,
        bias=True,
        act_cfg=None,
        norm_cfg=dict(type='GN', num_groups=32),
        num_outs=num_levels),
    region_seg_head=dict(
        type='RegionSegmentationHead',
        num_levels=num_levels,
        embed_dims=embed_dims,
        seg_threshold=0.5),
    depth_predictor=dict(
        type='MonoDGPDepthPredictor',
        embed_dims=embed_dims,
        **depth_bins,
        encoder=dict(
            num_layers=1,
            layer_cfg=dict(
                self_attn_cfg=dict(
                    embed_dims=embed_dims, num_heads=8, dropout=0.1),
                ffn_cfg=ffn_cfg))),
    positional_encoding=dict(num_feats=embed_dims // 2, normalize=True),
    encoder=dict(
        num_layers=num_layers,
        layer_cfg=dict(
            self_attn_cfg=dict(
                embed_dims=embed_dims, num_levels=num_levels, num_points=4),
            ffn_cfg=ffn_cfg)),
    decoder=dict(
        num_layers=num_layers,
        return_intermediate=True,
        layer_cfg=dict(
            self_attn_cfg=dict(embed_dims=embed_dims, num_heads=8,
                               dropout=0.1),
            cross_attn_cfg=dict(
                embed_dims=embed_dims, num_levels=num_levels, num_points=4),
            ffn_cfg=ffn_cfg),
        post_norm_cfg=None),
    decoder_3d=dict(
        num_layers=num_layers,
        return_intermediate=True,
        layer_cfg=dict(
            depth_cross_attn_cfg=dict(
                embed_dims=embed_dims, num_heads=8, dropout=0.1),
            self_attn_cfg=dict(embed_dims=embed_dims, num_heads=8,
                               dropout=0.1),
            cross_attn_cfg=dict(
                embed_dims=embed_dims, num_levels=num_levels, num_points=4),
            ffn_cfg=ffn_cfg),
        post_norm_cfg=None),
    bbox_head=dict(
        type='MonoDGPHead',
        num_classes=num_classes,
        embed_dims=embed_dims,
        num_layers=num_layers,
        # decodes through the packed trans_mat (the official decode of the
        # KITTI recipe is set in monodgp_kitti.py)
        bbox_coder=dict(type='GeometryErrorCoder',
                        depth_mode='geometry_error',
                        num_heading_bins=num_heading_bins,
                        min_box_height=1.0),
        loss_cls=dict(type='mmdet.FocalLoss', use_sigmoid=True, gamma=2.0,
                      alpha=0.25, loss_weight=2.0),
        loss_bbox=dict(type='mmdet.L1Loss', loss_weight=5.0),
        loss_iou=dict(type='mmdet.GIoULoss', loss_weight=2.0),
        loss_center=dict(type='mmdet.L1Loss', loss_weight=10.0),
        loss_dim=dict(type='MonoDGPDimAwareL1Loss', loss_weight=1.0),
        loss_heading=dict(type='MonoDGPHeadingBinLoss',
                          num_bins=num_heading_bins,
                          loss_weight=1.0),
        loss_depth=dict(type='MonoDGPLaplacianDepthLoss', loss_weight=1.0),
        loss_depth_map=dict(type='MonoDGPDepthMapFocalLoss', **depth_bins,
                            fg_weight=13.0, loss_weight=1.0),
        loss_region=dict(type='RegionDiceLoss', loss_weight=1.0)),
    train_cfg=dict(
        assigner=dict(
            type='MonoDGPGroupHungarianAssigner',
            match_costs=[
                # official eps is 1e-8
                dict(type='mmdet.FocalLossCost', weight=2.0, eps=1e-8),
                dict(type='MonoDGPBoxSidesL1Cost', weight=5.0),
                dict(type='mmdet.IoUCost', iou_mode='giou', weight=2.0),
                dict(type='MonoDGPCenter3DL1Cost', weight=10.0),
            ])),
    test_cfg=dict(score_thr=0.2, max_per_img=50))
