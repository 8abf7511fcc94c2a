# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""The peer configs in ``configs/`` (SMOKE, PGD, MonoFlex): their settings,
and each builds and runs one tiny forward."""
import pytest
import torch
from mmengine.config import Config

from model_utils import PEERS
from projects.MonoDGP.benchmarks import model_calls, synthetic_batch


@pytest.mark.parametrize('path', PEERS)
def test_peer_config_settings(path):
    cfg = Config.fromfile(path)
    assert cfg.custom_imports['imports'] == ['projects.MonoDGP.monodgp']
    assert cfg.train_dataloader.dataset.data_root == 'data/kitti/'
    assert cfg.test_dataloader.dataset.data_root == 'data/kitti/'
    # mmdet3d's KittiMetric scoring, with the CPU rotated IoU
    assert cfg.val_evaluator.type == 'MonoDGPKittiMetric'
    assert cfg.val_evaluator.protocol == 'mmdet3d'
    assert cfg.test_evaluator.ann_file == 'data/kitti/kitti_infos_val.pkl'
    pipelines = (cfg.train_dataloader.dataset.pipeline,
                 cfg.test_dataloader.dataset.pipeline)
    for pipeline in pipelines:  # no resize that leaves cam2img unscaled
        assert not {'Resize', 'mmdet.Resize'} & {t.type for t in pipeline}
    assert cfg.model.backbone.init_cfg.type == 'Pretrained'


@pytest.mark.parametrize('path', PEERS)
def test_peer_builds_and_runs_tiny_forward(path):
    cfg = model_calls.load_config(path)
    assert cfg.model.backbone.init_cfg is None
    model = model_calls.build_model(cfg).eval()
    inputs, samples = synthetic_batch.make_batch(1, (64, 128))
    with torch.no_grad():
        out = model_calls.predict(model, inputs, samples)
    tensors = model_calls.output_tensors(out)
    if tensors:  # MonoFlex: the head's raw outputs
        assert all(torch.isfinite(t).all() for t in tensors)
    else:
        assert len(out) == 1 and 'pred_instances_3d' in out[0]
