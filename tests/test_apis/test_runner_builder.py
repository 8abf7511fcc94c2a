# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""The tools' runner set-up (``apis/runner_builder.py``): distributed runs
on CPU use gloo and mmengine's DDP wrapper."""
from projects.MonoDGP.monodgp.apis import runner_builder


def test_setup_cpu_distributed_without_cuda(monkeypatch):
    monkeypatch.setattr(runner_builder.torch.cuda, 'is_available',
                        lambda: False)
    monkeypatch.setattr(runner_builder.torch_dist, 'is_initialized',
                        lambda: True)
    from mmengine.config import Config
    cfg = Config(dict(launcher='none'))
    runner_builder.setup_cpu_distributed(cfg)
    assert 'model_wrapper_cfg' not in cfg and 'env_cfg' not in cfg
    cfg = Config(dict(launcher='pytorch',
                      env_cfg=dict(dist_cfg=dict(backend='nccl'))))
    runner_builder.setup_cpu_distributed(cfg)
    assert cfg.env_cfg.dist_cfg.backend == 'gloo'
    assert cfg.model_wrapper_cfg.type == 'MMDistributedDataParallel'
    assert cfg.model_wrapper_cfg.device_ids is None
    cfg = Config(dict(launcher='pytorch'))  # no env_cfg at all
    runner_builder.setup_cpu_distributed(cfg)
    assert cfg.env_cfg.dist_cfg.backend == 'gloo'
    # an explicit CPU backend and wrapper are kept
    cfg = Config(dict(launcher='pytorch',
                      env_cfg=dict(dist_cfg=dict(backend='mpi')),
                      model_wrapper_cfg=dict(type='MyWrapper')))
    runner_builder.setup_cpu_distributed(cfg)
    assert cfg.env_cfg.dist_cfg.backend == 'mpi'
    assert cfg.model_wrapper_cfg == dict(type='MyWrapper', device_ids=None)
