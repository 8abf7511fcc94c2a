# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Slow: MonoDGP fits one synthetic image (the total loss halves)."""
import pytest
import torch
from mmdet3d.registry import MODELS

from model_utils import make_batch, model_cfg, set_scope


@pytest.mark.slow
def test_loss_halves_on_one_image():
    set_scope()
    torch.manual_seed(0)
    cfg = model_cfg()
    cfg.backbone.depth = 18
    model = MODELS.build(cfg)
    model.init_weights()
    model.train()
    optimizer = torch.optim.AdamW(
        [p for p in model.parameters() if p.requires_grad], lr=2e-4,
        weight_decay=1e-4)
    inputs, samples = make_batch((4, ), (128, 256))
    history = []
    for _ in range(40):
        losses = model.loss(inputs, samples)
        loss = sum(losses.values())
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        history.append(loss.item())
    assert all(torch.isfinite(torch.tensor(history)))
    assert min(history[-5:]) < 0.5 * history[0], history
