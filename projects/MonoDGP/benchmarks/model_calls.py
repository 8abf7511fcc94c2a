# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""Build any mmdet3d monocular detector from its config and run it.

:func:`predict`, :func:`compute_loss` and :func:`network_forward` run
``model.predict`` / ``model.loss`` / ``model._forward`` of every detector
but MonoFlex: mmdet3d 1.4.0's ``MonoFlexHead`` is broken in
``predict`` / ``loss`` / ``init_weights`` (see each function), so MonoFlex
runs its network forward and a surrogate loss instead
(:data:`MONOFLEX_NOTE` says what its numbers leave out).
"""
import logging

import torch
from torch import nn

__all__ = ['load_config', 'build_model', 'count_params', 'monoflex_head',
           'MONOFLEX_NOTE', 'predict', 'compute_loss', 'network_forward',
           'output_tensors', 'TensorForward', 'build_optim_wrapper',
           'train_step']


def _drop_pretrained(cfg):
    """Remove every ``init_cfg`` / ``pretrained`` that loads weights."""
    if isinstance(cfg, dict):
        init = cfg.get('init_cfg')
        if isinstance(init, dict) and init.get('type') == 'Pretrained':
            cfg['init_cfg'] = None
        if 'pretrained' in cfg and isinstance(cfg['pretrained'], str):
            cfg['pretrained'] = None
        for value in cfg.values():
            _drop_pretrained(value)
    elif isinstance(cfg, (list, tuple)):
        for value in cfg:
            _drop_pretrained(value)


def quiet_mmengine():
    """Silence mmengine's INFO logs (weight init, paramwise options)."""
    from mmengine.logging import MMLogger
    MMLogger.get_current_instance().setLevel(logging.WARNING)


def load_config(path, options=()):
    """The config of the plugin's loader (``KEY=VALUE`` ``options``
    merged) with pretrained weights off (the benchmarks never download)."""
    from projects.MonoDGP.monodgp.apis.config import load_config as load
    cfg = load(path, options)
    _drop_pretrained(cfg.model)
    return cfg


def build_model(cfg, device='cpu', seed=0):
    """Build and initialise ``cfg.model`` in mmdet3d's scope."""
    from mmdet3d.registry import MODELS
    from mmdet3d.utils import register_all_modules
    register_all_modules(init_default_scope=True)
    quiet_mmengine()
    torch.manual_seed(seed)
    model = MODELS.build(cfg.model)
    if monoflex_head(model) is None:
        model.init_weights()
    else:
        _init_monoflex(model)
    return model.to(device)


def _init_monoflex(model):
    """``init_weights`` of a MonoFlex detector.

    mmdet3d 1.4.0's ``MonoFlexHead.init_weights`` calls the parent's, which
    reads ``cls_convs`` / ``reg_convs`` that MonoFlex never builds
    (``AttributeError``); this does the rest of it.
    """
    from mmengine.model import xavier_init
    for name, child in model.named_children():
        if name != 'bbox_head' and hasattr(child, 'init_weights'):
            child.init_weights()
    head = model.bbox_head
    for m in head.modules():
        if isinstance(m, nn.Conv2d):
            nn.init.normal_(m.weight, std=0.01)
    head.conv_cls.bias.data.fill_(head.init_bias)
    xavier_init(head.conv_regs[4][0], gain=0.01)
    xavier_init(head.conv_regs[7][0], gain=0.01)
    for m in head.conv_regs.modules():
        if isinstance(m, nn.Conv2d) and m.bias is not None:
            nn.init.constant_(m.bias, 0)


def count_params(model):
    """``(total, trainable)`` parameter elements, shared ones once."""
    params = list(model.parameters())  # nn.Module yields each once
    total = sum(p.numel() for p in params)
    trainable = sum(p.numel() for p in params if p.requires_grad)
    return total, trainable


def monoflex_head(model):
    """The model's ``MonoFlexHead``, or None."""
    from mmdet3d.models.dense_heads import MonoFlexHead
    head = getattr(model, 'bbox_head', None)
    return head if isinstance(head, MonoFlexHead) else None


def _metas(samples):
    return [s.metainfo for s in samples]


#: what the MonoFlex numbers leave out (see ``predict`` / ``compute_loss``)
MONOFLEX_NOTE = (
    'mmdet3d 1.4.0 MonoFlexHead: predict/loss/init_weights and the decode '
    'calls of predict_by_feat/loss_by_feat are broken; latency is the '
    'network forward without post-processing, the training step uses a '
    'surrogate loss (mean of the outputs), not the MonoFlex losses')


def predict(model, inputs, samples):
    """Inference of one batch.

    mmdet3d 1.4.0's ``MonoFlexHead.predict`` calls ``forward`` without the
    image metas it needs, and ``predict_by_feat`` calls
    ``MonoFlexCoder.decode`` with a wrong signature, so MonoFlex stops at
    the head's outputs (the skipped top-k decoding is small).
    """
    head = monoflex_head(model)
    if head is None:
        return model.predict(inputs, samples)
    return head(model.extract_feat(inputs), _metas(samples))


def compute_loss(model, inputs, samples):
    """Loss dict of one batch.

    mmdet3d 1.4.0's ``MonoFlexHead.loss`` recurses into itself and
    ``loss_by_feat`` calls ``MonoFlexCoder.decode`` with a wrong signature,
    so MonoFlex gets a surrogate loss over all its outputs: the forward and
    backward of the network are timed, the MonoFlex losses are not.
    """
    head = monoflex_head(model)
    if head is None:
        return model.loss(inputs, samples)
    outs = head(model.extract_feat(inputs), _metas(samples))
    return dict(loss_surrogate=sum(t.mean() for t in output_tensors(outs)))


def network_forward(model, inputs, samples):
    """The network part of inference (``mode='tensor'``), for MAC counts."""
    head = monoflex_head(model)
    if head is None:
        return model._forward(inputs, samples)
    return head(model.extract_feat(inputs), _metas(samples))


def output_tensors(obj):
    """The tensors in a nested output, flattened to a tuple."""
    if isinstance(obj, torch.Tensor):
        return (obj, )
    if isinstance(obj, dict):
        obj = list(obj.values())
    if isinstance(obj, (list, tuple)):
        return tuple(t for item in obj for t in output_tensors(item))
    return ()


class TensorForward(nn.Module):
    """``network_forward`` as a module of the image tensor (for tracing)."""

    def __init__(self, model, samples):
        super().__init__()
        self.model = model
        self.samples = samples

    def forward(self, imgs):
        return output_tensors(
            network_forward(self.model, dict(imgs=imgs), self.samples))


def build_optim_wrapper(model, cfg):
    """The config's optimizer wrapper (AdamW lr 1e-4 if it has none)."""
    from mmengine.optim import build_optim_wrapper as build
    quiet_mmengine()
    optim_cfg = cfg.get('optim_wrapper') or dict(
        type='OptimWrapper', optimizer=dict(type='AdamW', lr=1e-4))
    return build(model, optim_cfg)


def train_step(model, optim_wrapper, inputs, samples):
    """Forward + loss + backward + optimizer step; returns the loss."""
    losses = compute_loss(model, inputs, samples)
    loss, _ = model.parse_losses(losses)
    optim_wrapper.update_params(loss)
    return loss.detach()
