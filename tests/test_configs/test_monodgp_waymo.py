# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""The Waymo front-camera config (``configs/monodgp_waymo.py``): it parses
and builds, and its model runs a loss and a predict pass at 768x512."""
import pytest
from mmdet3d.utils import register_all_modules
from mmengine.config import Config

from projects.MonoDGP.monodgp.datasets import monodgp_waymo_dataset  # noqa

from waymo_utils import CONFIG

__all__ = []

register_all_modules()


def test_config_builds_model():
    """The config parses, 768x512 input, and the model builds."""
    from mmdet3d.registry import MODELS
    cfg = Config.fromfile(CONFIG)
    assert cfg.auto_scale_lr.enable and cfg.auto_scale_lr.base_batch_size
    assert cfg.train_dataloader.dataset.load_interval == 3
    sizes = {t['input_size'] for t in cfg.train_pipeline + cfg.test_pipeline
             if t['type'] == 'MonoDGPAffineResize'}
    assert sizes == {(768, 512)}
    cfg.model.backbone.init_cfg = None
    import projects.MonoDGP.monodgp  # noqa: F401
    assert MODELS.build(cfg.model) is not None


@pytest.mark.slow
def test_waymo_model_forward_768x512():
    """One loss and one predict pass of the Waymo model at 768x512.

    ResNet-18 backbone (no pretrained weights) to keep it short; still
    ~35 s on 2 CPU cores, hence slow.
    """
    import torch
    from mmdet3d.registry import MODELS

    from model_utils import make_batch, set_scope
    set_scope()
    cfg = Config.fromfile(CONFIG).model
    cfg.backbone.init_cfg = None
    cfg.backbone.depth = 18
    torch.manual_seed(0)
    model = MODELS.build(cfg)
    model.init_weights()
    inputs, samples = make_batch((2, ), input_shape=(512, 768))
    model.train()
    losses = model.loss(inputs, samples)
    assert losses and all(torch.isfinite(v).all() for v in losses.values())
    model.eval()
    with torch.no_grad():
        results = model.predict(inputs, samples)
    assert len(results) == 1
    pred = results[0].pred_instances_3d  # untrained: may be empty
    assert pred.bboxes_3d.tensor.shape[1:] == (7, )
    assert len(pred.bboxes_3d) == len(pred.scores_3d) == len(pred.labels_3d)
