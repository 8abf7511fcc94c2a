# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Whole-model tests: every config builds and runs loss / predict /
_forward on a tiny CPU input; fidelity figures of the default config."""
import glob
import math

import pytest
import torch
from mmdet3d.registry import MODELS
from mmdet3d.structures import CameraInstance3DBoxes
from mmengine.config import Config

from model_utils import make_batch, set_scope

CONFIGS = sorted(
    p for p in glob.glob('projects/MonoDGP/configs/**/*.py', recursive=True)
    if '/_base_/' not in p)
DEFAULT = 'projects/MonoDGP/configs/monodgp_kitti.py'
TINY = (64, 128)  # smallest input whose 4 levels halve exactly


def build(path, **overrides):
    set_scope()
    cfg = Config.fromfile(path).model
    cfg.backbone.init_cfg = None
    cfg.update(overrides)
    torch.manual_seed(0)
    model = MODELS.build(cfg)
    model.init_weights()
    return model


@pytest.fixture(scope='module')
def default_model():
    return build(DEFAULT)


def test_default_config_trainable_parameters(default_model):
    # official trainable 41,941,167 minus its 1,141,542 dead parameters
    trainable = sum(p.numel() for p in default_model.parameters()
                    if p.requires_grad)
    assert trainable == 40_799_625


def test_default_loss_keys_and_finiteness(default_model):
    default_model.train()
    inputs, samples = make_batch((3, 0), TINY)  # one image has no objects
    losses = default_model.loss(inputs, samples)
    for prefix in ('', 'd0.', 'd1.'):
        for term in ('cls', 'bbox', 'iou', 'center', 'dim', 'heading',
                     'depth'):
            assert prefix + 'loss_' + term in losses
    for lvl in range(3):
        assert f'd2d{lvl}.loss_cls' in losses
        assert f'd2d{lvl}.loss_depth' not in losses
    assert 'loss_depth_map' in losses and 'loss_region' in losses
    for key, value in losses.items():
        assert torch.isfinite(value), key
    sum(losses.values()).backward()
    grads = [p.grad for p in default_model.parameters() if p.requires_grad]
    assert all(g is not None for g in grads)


def test_no_objects_at_all(default_model):
    default_model.train()
    inputs, samples = make_batch((0, 0), TINY)
    losses = default_model.loss(inputs, samples)
    assert all(torch.isfinite(v) for v in losses.values())
    assert losses['loss_bbox'] == 0 and losses['loss_depth'] == 0
    assert losses['loss_cls'] > 0


def test_group_zero_only_at_inference(default_model):
    inputs, samples = make_batch((2, 1), TINY)
    default_model.train()
    with torch.no_grad():
        train_out = default_model._forward(inputs, samples)
    default_model.eval()
    with torch.no_grad():
        test_out = default_model._forward(inputs, samples)
    assert train_out['cls_scores'].shape == (3, 2, 550, 3)
    assert test_out['cls_scores'].shape == (3, 2, 50, 3)
    assert test_out['box6d'].shape == (3, 2, 50, 6)
    assert test_out['depth'].shape == (3, 2, 50, 2)
    assert test_out['heading'].shape == (3, 2, 50, 24)
    assert test_out['cls_scores_2d'].shape == (3, 2, 50, 3)


def test_predict_contract(default_model):
    default_model.eval()
    default_model.bbox_head.test_cfg['score_thr'] = 0.0
    inputs, samples = make_batch((2, 1), TINY)
    with torch.no_grad():
        results = default_model.predict(inputs, samples)
    default_model.bbox_head.test_cfg['score_thr'] = 0.2
    for res in results:
        pred3d, pred2d = res.pred_instances_3d, res.pred_instances
        assert isinstance(pred3d.bboxes_3d, CameraInstance3DBoxes)
        assert len(pred3d.bboxes_3d) == 50 == len(pred3d.scores_3d)
        assert pred3d.labels_3d.max() < 3
        assert pred2d.bboxes.shape == (50, 4)
        # the predicted alpha, from which ry follows with the 2D box centre
        alpha = pred3d.alphas
        assert alpha.shape == (50, ) and (alpha.abs() <= math.pi).all()
        cam2img = torch.tensor(res.metainfo['cam2img'])
        u = (pred2d.bboxes[:, 0] + pred2d.bboxes[:, 2]) / 2
        ray = torch.atan2(u - cam2img[0, 2], cam2img[0, 0])
        delta = pred3d.bboxes_3d.yaw - alpha - ray
        assert torch.allclose(torch.remainder(delta + 1, 2 * math.pi),
                              torch.ones(50), atol=1e-5)


def test_padded_batch(default_model):
    default_model.eval()
    inputs, samples = make_batch((1, 1), TINY)
    samples[1].set_metainfo(dict(img_shape=(48, 100)))
    with torch.no_grad():
        out = default_model._forward(inputs, samples)
    assert torch.isfinite(out['box6d']).all()


def test_group_isolation_switch():
    model = build(DEFAULT, **{'group_attn_isolated': True})
    model.train()
    inputs, samples = make_batch((2, 1), TINY)
    losses = model.loss(inputs, samples)
    assert all(torch.isfinite(v) for v in losses.values())
    mask = model.self_attn_mask(550, torch.device('cpu'))
    assert mask.shape == (550, 550) and mask.sum() == 550 * 500


@pytest.mark.parametrize('path', [p for p in CONFIGS if p != DEFAULT])
def test_every_config_runs(path):
    model = build(path)
    model.train()
    inputs, samples = make_batch((2, 1), TINY)
    losses = model.loss(inputs, samples)
    assert losses and all(torch.isfinite(v) for v in losses.values())
    model.eval()
    with torch.no_grad():
        results = model.predict(inputs, samples)
        raw = model._forward(inputs, samples)
    assert len(results) == 2
    assert raw['cls_scores'].shape[-2:] == (50, 3)


def test_built_without_init_weights_holds_no_uninitialised_memory():
    """mmdet3d's ``init_model`` builds and loads without ``init_weights``:
    nothing may rely on it to overwrite uninitialised memory (which torch's
    deterministic mode fills with NaN here)."""
    set_scope()
    cfg = Config.fromfile(DEFAULT).model
    cfg.backbone.init_cfg = None
    deterministic = torch.are_deterministic_algorithms_enabled()
    torch.use_deterministic_algorithms(True)
    try:
        model = MODELS.build(cfg)
    finally:
        torch.use_deterministic_algorithms(deterministic)
    tensors = dict(model.named_parameters(), **dict(model.named_buffers()))
    unset = [name for name, t in tensors.items()
             if t.is_floating_point() and not torch.isfinite(t).all()]
    assert unset == []
