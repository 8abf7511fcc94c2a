# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""The command-line switches of ``tools/train.py``, ``tools/test.py`` and
``tools/demo.py`` applied to a config (the tools parse them; mmdet3d's
tools do this inside each script).

``score_thr`` of :func:`cfg_for_testing` is what ``--score-thr`` is in
mmdet3d's ``tools/test.py``: the threshold of the pictures (on the score they
draw), never of the evaluation. A model's own threshold (MonoDGP:
``model.test_cfg.score_thr``, the official 0.2 on the class probability) is
a model setting like any other (``--cfg-options
model.test_cfg.score_thr=T``). Without ``score_thr`` the pictures show every
detection a model with its own threshold keeps, and mmdet3d's 0.1 cut for
the others.
"""
import logging
import os
import os.path as osp
from typing import Optional

import torch
from mmengine.config import Config, ConfigDict
from mmengine.logging import print_log
from mmengine.utils import digit_version

from ..errors import InputError

__all__ = [
    'DEFAULT_PICTURE_THR', 'PICTURE_SUFFIXES', 'cfg_for_training',
    'model_has_threshold', 'picture_threshold',
    'trigger_visualization_hook', 'cfg_for_testing', 'empty_pictures_note',
    'fused_adamw_on_cpu', 'cfg_for_demo'
]

#: Picture threshold of mmdet3d's visualisation hook (its default), for
#: models without a threshold of their own and no --score-thr.
DEFAULT_PICTURE_THR = 0.1
#: Files the visualisation hook writes.
PICTURE_SUFFIXES = ('.png', '.jpg')


# ------------------------------------------------------------------ train
def cfg_for_training(cfg: Config,
                     amp: bool = False,
                     sync_bn: str = 'none',
                     auto_scale_lr: bool = False,
                     resume: Optional[str] = None) -> Config:
    """``cfg`` with the switches of ``tools/train.py``, changed in place.

    Args:
        cfg (Config): The loaded config.
        amp (bool): Mixed precision (``AmpOptimWrapper``; CUDA only).
        sync_bn (str): ``'none'``, ``'torch'`` or ``'mmcv'``.
        auto_scale_lr (bool): Scale the lr with the total batch size.
        resume (str, optional): A checkpoint, ``'auto'`` (the work dir's
            latest) or None.

    Returns:
        Config: ``cfg``.
    """
    if amp and not torch.cuda.is_available():
        raise InputError(
            '--amp needs a CUDA device: mmengine 0.10\'s AmpOptimWrapper has '
            'no CPU path')
    if amp:
        optim_type = cfg.optim_wrapper.get('type', 'OptimWrapper')
        if optim_type == 'AmpOptimWrapper':
            print_log(
                'AMP training is already enabled in your config.',
                logger='current',
                level=logging.WARNING)
        else:
            assert optim_type == 'OptimWrapper', (
                '`--amp` is only supported with `OptimWrapper`, got '
                f'{optim_type}.')
            cfg.optim_wrapper.type = 'AmpOptimWrapper'
            cfg.optim_wrapper.loss_scale = 'dynamic'
    if sync_bn != 'none':
        cfg.sync_bn = sync_bn
    if auto_scale_lr:
        if not ('auto_scale_lr' in cfg
                and 'base_batch_size' in cfg.auto_scale_lr):
            raise RuntimeError('Can not find "auto_scale_lr" or '
                               '"auto_scale_lr.base_batch_size" in your '
                               'configuration file.')
        cfg.auto_scale_lr.enable = True
    if resume == 'auto':
        cfg.resume = True
        cfg.load_from = None
    elif resume is not None:
        cfg.resume = True
        cfg.load_from = resume
    return cfg


# ------------------------------------------------------------------- test
def model_has_threshold(cfg: Config) -> bool:
    """Whether the model drops detections below a score itself."""
    return 'score_thr' in (cfg.model.get('test_cfg') or {})


def picture_threshold(cfg: Config, score_thr=None) -> float:
    """Threshold of the pictures: ``score_thr``, else none on top of the
    model's own threshold, else mmdet3d's default."""
    if score_thr is not None:
        return float(score_thr)
    return 0.0 if model_has_threshold(cfg) else DEFAULT_PICTURE_THR


def trigger_visualization_hook(cfg: Config,
                               score_thr=None,
                               show: bool = False,
                               show_dir: Optional[str] = None,
                               wait_time: float = 2,
                               task: str = 'mono_det') -> Config:
    """Turn on the config's visualisation hook (``show`` and / or
    pictures in ``show_dir``, made absolute: mmdet3d's hook puts a relative
    folder under ``work_dir/<timestamp>``)."""
    default_hooks = cfg.default_hooks
    if 'visualization' not in default_hooks:
        raise InputError(
            'VisualizationHook must be included in default_hooks. Refer to '
            'usage "visualization=dict(type=\'Det3DVisualizationHook\')"')
    hook = default_hooks['visualization']
    hook['draw'] = True
    if show:
        hook['show'] = True
        hook['wait_time'] = wait_time
    if show_dir:
        hook['test_out_dir'] = osp.abspath(show_dir)
    hook['vis_task'] = task
    hook['score_thr'] = picture_threshold(cfg, score_thr)
    return cfg


def cfg_for_testing(cfg: Config,
                    checkpoint: str,
                    score_thr=None,
                    show: bool = False,
                    show_dir: Optional[str] = None,
                    wait_time: float = 2,
                    task: str = 'mono_det',
                    format_only: bool = False,
                    submission_dir: Optional[str] = None,
                    fuse_conv_bn: bool = False) -> Config:
    """``cfg`` with the switches of ``tools/test.py``, changed in place:
    the checkpoint, the pictures and their ``score_thr`` (module
    docstring), the
    KITTI submission files (``format_only``, into ``submission_dir``) and
    the conv + batch-norm folding (``MonoDGPFuseConvBNHook``)."""
    cfg.load_from = checkpoint
    if fuse_conv_bn:
        cfg.custom_hooks = list(cfg.get('custom_hooks', [])) + [
            dict(type='MonoDGPFuseConvBNHook')
        ]
    if show or show_dir:
        cfg = trigger_visualization_hook(cfg, score_thr, show, show_dir,
                                         wait_time, task)
    if format_only:
        if not submission_dir:
            raise InputError('--format-only needs --submission-dir')
        evaluators = cfg.test_evaluator
        if isinstance(evaluators, (dict, ConfigDict)):
            evaluators = [evaluators]
        for evaluator in evaluators:
            evaluator['format_only'] = True
            evaluator['submission_prefix'] = submission_dir
    return cfg


def empty_pictures_note(show_dir: str, cfg: Config) -> Optional[str]:
    """What to say when ``show_dir`` got no picture at all, else None."""
    found = [
        name for _, _, files in os.walk(show_dir) for name in files
        if name.endswith(PICTURE_SUFFIXES)
    ]
    if found:
        return None
    picture_thr = cfg.default_hooks.visualization.score_thr
    if not model_has_threshold(cfg):
        return (f'No picture was written to {show_dir}: no frame had a '
                f'detection scored above {picture_thr:g} (mmdet3d\'s '
                'visualiser skips such frames); lower --score-thr to see '
                'weaker detections.')
    return (f'No picture was written to {show_dir}: no frame had a '
            'detection the model keeps (class probability >= '
            f'model.test_cfg.score_thr = {cfg.model.test_cfg.score_thr:g})'
            f' scored above {picture_thr:g} (mmdet3d\'s visualiser skips '
            'such frames); lower --score-thr, or the model\'s threshold '
            'with --cfg-options model.test_cfg.score_thr=T, to see weaker '
            'detections.')


# ------------------------------------------------------------------- demo
def fused_adamw_on_cpu() -> bool:
    """Whether torch has the fused AdamW kernel for CPU tensors (2.4+)."""
    return digit_version(torch.__version__) >= digit_version('2.4.0')


def cfg_for_demo(cfg: Config,
                 data_root: str,
                 work_dir: str,
                 vis_interval: int,
                 fused_adamw: bool,
                 cfg_options: Optional[dict] = None) -> Config:
    """The demo's run of ``cfg``, changed in place: data under
    ``data_root``, pictures of every ``vis_interval``-th val image, no
    validation, the fused AdamW kernel where ``fused_adamw``, then
    ``cfg_options``."""
    optimizer = cfg.optim_wrapper.optimizer
    if optimizer.type == 'AdamW' and fused_adamw:
        # one kernel instead of a loop over every parameter tensor (the
        # config itself stays valid for torch < 2.4)
        optimizer.setdefault('fused', True)
    root = data_root.rstrip('/') + '/'
    for loader in ('train_dataloader', 'test_dataloader'):
        cfg[loader].dataset.data_root = root
    cfg.test_evaluator.ann_file = root + 'kitti_infos_val.pkl'
    cfg.default_hooks.visualization = dict(
        type='Det3DVisualizationHook',
        draw=True,
        vis_task='mono_det',
        interval=vis_interval,
        score_thr=0.0,
        test_out_dir='demo_vis')
    # (the model's own class-probability threshold decides what is drawn)
    # the final test evaluates the same last weights; a validation after
    # the last epoch (mmengine always runs one) would repeat it (and
    # mmdet3d 1.4's hook crashes in validation on a frame without
    # predictions: add_image(None))
    cfg.val_cfg = cfg.val_dataloader = cfg.val_evaluator = None
    cfg.default_hooks.checkpoint.save_best = None
    if cfg_options:
        cfg.merge_from_dict(cfg_options)
    cfg.work_dir = work_dir
    return cfg
