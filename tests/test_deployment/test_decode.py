# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""The decoding of the exported graph's outputs
(``deployment/decode.py``): ``MonoDGPHead.predict_by_feat``'s detections."""
import numpy as np
import torch
from mmdet3d.registry import MODELS

from deployment_utils import INPUT_SHAPE
from model_utils import model_cfg, set_scope
from projects.MonoDGP.monodgp.deployment import (DecodeSettings,
                                                 decode_detections,
                                                 example_inputs)


def test_runtime_decode_equals_the_head():
    """``decode_detections`` gives ``MonoDGPHead.predict_by_feat``'s
    detections for the same raw outputs (both mappings; the packed
    trans_mat of a random crop, shifted and scaled)."""
    from projects.MonoDGP.monodgp.datasets.transforms.affine_resize import \
        MonoDGPAffineResize
    set_scope()
    gen = torch.Generator().manual_seed(0)
    np.random.seed(1)
    resized = MonoDGPAffineResize(input_size=INPUT_SHAPE[::-1],
                                  random_crop=1.0)(
        dict(img=np.zeros((375, 1242, 3), np.uint8),
             cam2img=np.eye(4).tolist()))
    assert resized['trans_mat'][0, 2] != 0
    for mapping in ('image_size', 'trans_mat'):
        cfg = model_cfg().bbox_head
        cfg.bbox_coder.original_mapping = mapping
        head = MODELS.build(
            dict(cfg, train_cfg=None, test_cfg=dict(score_thr=0.8)))
        nq = 50
        outs = dict(
            cls_scores=torch.randn(1, 1, nq, 3, generator=gen),
            box6d=torch.rand(1, 1, nq, 6, generator=gen) * 0.3 + 0.1,
            size_3d=torch.rand(1, 1, nq, 3, generator=gen) * 3,
            heading=torch.randn(1, 1, nq, 24, generator=gen),
            depth=torch.rand(1, 1, nq, 2, generator=gen) * 40)
        cam2img = np.array(example_inputs(INPUT_SHAPE)['cam2img'][0])
        meta = dict(cam2img=cam2img.tolist(), ori_shape=(375, 1242),
                    img_shape=INPUT_SHAPE, trans_mat=resized['trans_mat'])
        res_3d, res_2d = (r[0] for r in head.predict_by_feat(outs, [meta]))
        dets = decode_detections(
            {k: v[0, 0].numpy() for k, v in outs.items()}, cam2img, meta,
            DecodeSettings.from_model_cfg(
                dict(bbox_head=cfg, test_cfg=dict(score_thr=0.8))))
        assert 0 < len(dets['labels']) < 50
        np.testing.assert_array_equal(dets['labels'], res_3d.labels_3d)
        np.testing.assert_allclose(dets['scores'], res_3d.scores_3d,
                                   rtol=1e-5)
        np.testing.assert_allclose(
            dets['bboxes_3d'], res_3d.bboxes_3d.tensor, rtol=1e-5,
            atol=1e-4)
        np.testing.assert_allclose(dets['bboxes'], res_2d.bboxes, rtol=1e-5,
                                   atol=1e-3)
        np.testing.assert_allclose(dets['alphas'], res_3d.alphas, atol=1e-5)
