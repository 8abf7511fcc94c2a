# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""The tools' runner set-up (``apis/runner_builder.py``): distributed runs
on CPU use gloo and mmengine's DDP wrapper, and the tools close the process
group they made."""
import pytest

from model_utils import free_port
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


def _one_rank_group(monkeypatch):
    monkeypatch.setenv('MASTER_ADDR', '127.0.0.1')
    monkeypatch.setenv('MASTER_PORT', str(free_port()))
    runner_builder.torch_dist.init_process_group('gloo', rank=0,
                                                 world_size=1)
    barriers = []
    original = runner_builder.torch_dist.barrier
    monkeypatch.setattr(runner_builder.torch_dist, 'barrier',
                        lambda: barriers.append(1) or original())
    return barriers


def test_distributed_run_closes_the_group_after_a_barrier(monkeypatch):
    barriers = _one_rank_group(monkeypatch)
    with runner_builder.distributed_run():
        assert runner_builder.torch_dist.is_initialized()
    assert not runner_builder.torch_dist.is_initialized()
    assert barriers == [1]


def test_distributed_run_after_an_error_waits_for_no_rank(monkeypatch):
    barriers = _one_rank_group(monkeypatch)
    with pytest.raises(KeyError):
        with runner_builder.distributed_run():
            raise KeyError('a rank failed')
    assert not runner_builder.torch_dist.is_initialized()
    assert barriers == []  # the others may never reach a barrier
    with runner_builder.distributed_run():  # no group: nothing to close
        pass
