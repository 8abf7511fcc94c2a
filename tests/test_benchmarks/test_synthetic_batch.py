# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""The benchmark's synthetic batches (``analysis/synthetic_batch.py``): the
metainfo every model reads."""
from projects.MonoDGP.benchmarks import synthetic_batch


def test_samples_carry_the_peer_metainfo():
    inputs, samples = synthetic_batch.make_batch(2, (64, 128), num_gts=3)
    assert inputs['imgs'].shape == (2, 3, 64, 128)
    meta = samples[0].metainfo
    for key in ('cam2img', 'trans_mat', 'affine_aug', 'pad_shape',
                'img_shape', 'scale_factor', 'box_type_3d'):
        assert key in meta
    assert len(samples[1].gt_instances_3d) == 3
    assert samples[1].gt_region_mask.shape == (64, 128)


def test_samples_carry_the_trans_mat_each_model_reads():
    """MonoDGP decodes through ``trans_mat`` (original -> input pixels):
    the synthetic original is the input, so its 2D heights and geometric
    depth must come out unscaled; SMOKE's heads read image -> heatmap."""
    from projects.MonoDGP.monodgp.geometry_error_coder import original_height
    from projects.MonoDGP.monodgp.monodgp import MonoDGP
    model = MonoDGP.__new__(MonoDGP)
    stride = synthetic_batch.trans_mat_stride(model)
    _, samples = synthetic_batch.make_batch(1, (64, 128),
                                            trans_mat_stride=stride)
    assert original_height(samples[0].metainfo, 'trans_mat') == 64
    assert synthetic_batch.trans_mat_stride(object()) == 4
    _, samples = synthetic_batch.make_batch(1, (64, 128))
    assert samples[0].metainfo['trans_mat'][0, 0] == 0.25
