# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Slow: MonoDGP under mmengine's DDP wrapper equals one process.

Two CPU processes (gloo) each train on one image of a two-image batch with
``MMDistributedDataParallel`` + ``OptimWrapper(SGD)``; one plain process
trains on both images as a batch of 2. With dropout off, the per-image
group Hungarian matching, the averaged gradients and the ``reduce_mean``-ed
loss normaliser of ``MonoDGPHead.loss_by_feat``, the rank-averaged losses
and the parameters after the steps equal the single process ones.

Two losses are normalised by a per-process batch statistic and so are not
DDP-invariant by design (as in the official single-GPU code): the no-grad
compensation ``mean|p - g| / mean(|p - g| / g)`` of ``MonoDGPDimAwareL1Loss``
and the one dice over the whole batch of ``RegionDiceLoss``. Their weights are
set to 0 here: they stay in the graph (so DDP still sees every parameter used)
without moving the comparison.

The run also checks that ``find_unused_parameters=False`` (mmengine's
default) works: with an unused parameter the DDP reducer raises in the
second iteration.
"""
import os
import os.path as osp
import socket
import subprocess
import sys

import pytest
import torch
from torch import nn

from model_utils import REPO, make_demo_set
from projects.MonoDGP.monodgp.apis import runner_builder
from projects.MonoDGP.monodgp.apis.tool_configs import cfg_for_training

WORLD_SIZE = 2
NUM_GTS = (3, 1)
INPUT_SHAPE = (64, 128)
STEPS = 3
LR = 1e-5
CONFIG = osp.join(REPO, 'projects/MonoDGP/configs/monodgp_kitti.py')


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind(('127.0.0.1', 0))
        return sock.getsockname()[1]


def _build_model():
    from mmdet3d.registry import MODELS

    from model_utils import model_cfg, set_scope
    set_scope()
    torch.manual_seed(0)
    cfg = model_cfg()
    cfg.backbone.depth = 18
    cfg.bbox_head.loss_dim.loss_weight = 0.
    cfg.bbox_head.loss_region.loss_weight = 0.
    model = MODELS.build(cfg)
    model.init_weights()
    for module in model.modules():
        if isinstance(module, nn.Dropout):
            module.p = 0.
        elif isinstance(module, nn.MultiheadAttention):
            module.dropout = 0.  # a float, not a module
    model.train()
    return model


def _optim_wrapper(model):
    from mmengine.optim import OptimWrapper
    params = [p for p in model.parameters() if p.requires_grad]
    return OptimWrapper(torch.optim.SGD(params, lr=LR))


def _data(indices):
    """The data of the images ``indices`` in the data preprocessor's
    format (pixel values in [0, 255])."""
    from model_utils import make_batch
    inputs, samples = make_batch(NUM_GTS, INPUT_SHAPE)
    imgs = (inputs['imgs'] * 50 + 128).clamp(0, 255)
    return dict(
        inputs=dict(img=[imgs[i] for i in indices]),
        data_samples=[samples[i] for i in indices])


def _train(model, optim_wrapper, indices):
    history = []
    for _ in range(STEPS):
        log_vars = model.train_step(_data(indices), optim_wrapper)
        history.append({k: v.item() for k, v in log_vars.items()})
    return history


def _worker(rank, port, out_dir):
    import torch.distributed as dist
    from mmengine.model import MMDistributedDataParallel
    torch.set_num_threads(1)
    os.environ.update(
        MASTER_ADDR='127.0.0.1', MASTER_PORT=str(port), RANK=str(rank),
        LOCAL_RANK=str(rank), WORLD_SIZE=str(WORLD_SIZE))
    dist.init_process_group('gloo', rank=rank, world_size=WORLD_SIZE)
    try:
        model = _build_model()
        # what Runner.wrap_model builds, less the (GPU) device_ids
        ddp = MMDistributedDataParallel(
            module=model, device_ids=None, broadcast_buffers=False,
            find_unused_parameters=False)
        history = _train(ddp, _optim_wrapper(model), [rank])
        state = {k: v.detach().clone() for k, v in model.state_dict().items()}
        torch.save(dict(history=history, state=state),
                   os.path.join(out_dir, f'rank{rank}.pth'))
    finally:
        dist.destroy_process_group()


@pytest.mark.slow
def test_ddp_matches_single_process(tmp_path):
    import torch.multiprocessing as mp
    mp.spawn(_worker, args=(_free_port(), str(tmp_path)), nprocs=WORLD_SIZE,
             join=True)
    ranks = [
        torch.load(tmp_path / f'rank{r}.pth', weights_only=False)
        for r in range(WORLD_SIZE)
    ]

    num_threads = torch.get_num_threads()
    torch.set_num_threads(min(2, num_threads))
    try:
        model = _build_model()
        single = _train(model, _optim_wrapper(model),
                        list(range(WORLD_SIZE)))
    finally:
        torch.set_num_threads(num_threads)

    for step, expected in enumerate(single):
        print(f'step {step}: single loss {expected["loss"]:.6f}, ddp '
              + ', '.join(f'rank{i} {r["history"][step]["loss"]:.6f}'
                          for i, r in enumerate(ranks)))
        # the first step compares the same weights: float noise only; the
        # later ones weights that differ by float noise in the gradients,
        # which near-tied Hungarian costs of a fresh model can amplify
        rel, key_rel = (1e-5, 1e-5) if step == 0 else (1e-3, 2e-2)
        for key, value in expected.items():
            ddp_mean = sum(r['history'][step][key]
                           for r in ranks) / WORLD_SIZE
            tol = rel if key == 'loss' else key_rel
            assert ddp_mean == pytest.approx(value, rel=tol, abs=1e-5), (
                step, key, ddp_mean, value)
    # the model trains, so the later steps compare different weights
    assert single[-1]['loss'] != pytest.approx(single[0]['loss'], rel=1e-3)

    for key, value in model.state_dict().items():
        for rank in ranks:
            torch.testing.assert_close(
                rank['state'][key], value, rtol=1e-3, atol=1e-5, msg=key)


@pytest.mark.parametrize('impl', ['torch', 'mmcv'])
def test_sync_bn_option_sets_cfg(impl):
    # Runner.wrap_model converts BN with cfg.sync_bn when distributed
    from mmengine.config import Config
    cfg = cfg_for_training(Config.fromfile(CONFIG), sync_bn=impl)
    assert cfg.sync_bn == impl
    cfg = cfg_for_training(Config.fromfile(CONFIG))
    assert cfg.get('sync_bn') is None


@pytest.mark.parametrize('script,num_pos', [('dist_train.sh', 2),
                                            ('dist_test.sh', 3)])
def test_dist_scripts_use_torchrun(script, num_pos):
    text = open(osp.join(REPO, 'tools', script)).read()
    assert 'torchrun' in text and 'torch.distributed.launch' not in text
    assert '--launcher pytorch' in text
    for var in ('NNODES', 'NODE_RANK', 'PORT', 'MASTER_ADDR', 'PYTHONPATH'):
        assert var in text
    assert f'"${{@:{num_pos + 1}}}"' in text


def test_dist_train_script_reaches_train_py():
    # torchrun, the repo root on PYTHONPATH and the argument passing; the
    # --help of tools/train.py exits before any process group is made
    env = dict(os.environ, PORT=str(_free_port()),
               PATH=osp.dirname(sys.executable) + os.pathsep +
               os.environ.get('PATH', ''))
    proc = subprocess.run(
        ['bash', osp.join(REPO, 'tools', 'dist_train.sh'), CONFIG, '1',
         '--help'], env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert '--sync-bn' in proc.stdout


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


def _run_dist_script(script, args, work_dir):
    env = dict(os.environ, PORT=str(_free_port()), OMP_NUM_THREADS='1',
               PATH=osp.dirname(sys.executable) + os.pathsep +
               os.environ.get('PATH', ''))
    proc = subprocess.run(
        ['bash', osp.join(REPO, 'tools', script), *args],
        env=env, capture_output=True, text=True, timeout=600, cwd=work_dir)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    return proc.stdout + proc.stderr


@pytest.mark.skipif(torch.cuda.is_available(), reason='the CPU (gloo) path')
def test_dist_train_and_test_scripts_run_on_cpu(tmp_path):
    # the real launchers on a machine without CUDA: 2 gloo processes train
    # the demo config for 2 iterations and test the checkpoint (KittiMetric
    # over both ranks' results)
    root = make_demo_set(tmp_path / 'demo_kitti', num_train=4, num_val=2)
    config = osp.join(REPO, 'projects/MonoDGP/configs/monodgp_demo.py')
    data = [
        f'train_dataloader.dataset.data_root={root}/',
        f'test_dataloader.dataset.data_root={root}/',
        f'test_evaluator.ann_file={root}/kitti_infos_val.pkl',
        'train_dataloader.num_workers=0', 'test_dataloader.num_workers=0',
        'train_dataloader.persistent_workers=False',
        'test_dataloader.persistent_workers=False'
    ]
    work_dir = tmp_path / 'work'
    log = _run_dist_script('dist_train.sh', [
        config, '2', '--work-dir', str(work_dir), '--cfg-options',
        'train_cfg.max_epochs=1', 'train_cfg.val_interval=2',
        'train_dataloader.batch_size=1', 'default_hooks.logger.interval=1',
        'val_dataloader=None',
        'val_cfg=None', 'val_evaluator=None', *data
    ], tmp_path)
    # mmengine's environment banner calls the world size "GPU number"
    assert 'Distributed training: True' in log and 'GPU number: 2' in log
    assert 'Epoch(train) [1][2/2]' in log
    ckpt = work_dir / 'epoch_1.pth'
    assert ckpt.is_file()
    log = _run_dist_script('dist_test.sh', [
        config, str(ckpt), '2', '--work-dir', str(work_dir / 'test'),
        '--cfg-options', *data
    ], tmp_path)
    assert 'Epoch(test) [1/1]' in log
    assert 'Car_3D_AP40_moderate_strict' in log
