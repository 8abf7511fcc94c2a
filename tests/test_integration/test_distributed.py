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

import pytest
import torch
from torch import nn

from model_utils import free_port

WORLD_SIZE = 2
NUM_GTS = (3, 1)
INPUT_SHAPE = (64, 128)
STEPS = 3
LR = 1e-5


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
        history.append({k: float(v) for k, v in log_vars.items()})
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
    mp.spawn(_worker, args=(free_port(), str(tmp_path)), nprocs=WORLD_SIZE,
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
